//! Compact binary form of a [`Module`]: `b"STPRIR"`, a version byte, then a pre-order
//! walk with LEB128 integers and one tag byte per node. Decoding never panics and
//! bounds its own recursion and allocations, so any bytes are safe to feed it; what it
//! returns still has to pass [`crate::validate`] before use.

use crate::{BinOp, ErrKind, Expr, Fun, Func, Module, Ret, Stmt, Ty, UnOp};

const MAGIC: &[u8; 6] = b"STPRIR";
const VERSION: u8 = 1;
/// Deeper than any valid module (validate allows 64) but far from the native stack.
const MAX_DECODE_DEPTH: usize = 200;

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DecodeError {
    pub offset: usize,
    pub what: &'static str,
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "bad IR bytes at offset {}: {}", self.offset, self.what)
    }
}
impl std::error::Error for DecodeError {}

pub fn encode(m: &Module) -> Vec<u8> {
    let mut w = Vec::with_capacity(256);
    w.extend_from_slice(MAGIC);
    w.push(VERSION);
    put_uint(&mut w, m.object.len() as u64);
    w.extend_from_slice(m.object.as_bytes());
    put_func(&mut w, &m.predicate);
    match &m.bbox {
        Some(b) => {
            w.push(1);
            put_func(&mut w, b);
        }
        None => w.push(0),
    }
    w
}

fn put_uint(w: &mut Vec<u8>, mut v: u64) {
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            w.push(byte);
            return;
        }
        w.push(byte | 0x80);
    }
}

fn index_of<T: PartialEq>(all: &[T], x: &T) -> u8 {
    all.iter().position(|a| a == x).unwrap_or(0) as u8
}

fn put_ty(w: &mut Vec<u8>, t: Ty) {
    w.push(match t {
        Ty::F64 => 0,
        Ty::I64 => 1,
        Ty::Bool => 2,
    });
}

fn put_func(w: &mut Vec<u8>, f: &Func) {
    put_uint(w, f.params as u64);
    put_uint(w, f.locals.len() as u64);
    f.locals.iter().for_each(|t| put_ty(w, *t));
    put_stmts(w, &f.body);
}

fn put_stmts(w: &mut Vec<u8>, body: &[Stmt]) {
    put_uint(w, body.len() as u64);
    for s in body {
        match s {
            Stmt::Set(slot, e) => {
                w.push(0);
                put_uint(w, *slot as u64);
                put_expr(w, e);
            }
            Stmt::If(c, a, b) => {
                w.push(1);
                put_expr(w, c);
                put_stmts(w, a);
                put_stmts(w, b);
            }
            Stmt::Block(b) => {
                w.push(2);
                put_stmts(w, b);
            }
            Stmt::Exit(n) => {
                w.push(3);
                put_uint(w, *n as u64);
            }
            Stmt::Return(Ret::Value(es)) => {
                w.push(4);
                put_uint(w, es.len() as u64);
                es.iter().for_each(|e| put_expr(w, e));
            }
            Stmt::Return(Ret::NotBool) => w.push(5),
            Stmt::Return(Ret::Raise(k)) => {
                w.push(6);
                w.push(index_of(&ErrKind::ALL, k));
            }
        }
    }
}

fn put_expr(w: &mut Vec<u8>, e: &Expr) {
    match e {
        Expr::F(v) => {
            w.push(0);
            w.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        Expr::I(v) => {
            w.push(1);
            put_uint(w, ((*v << 1) ^ (*v >> 63)) as u64);
        }
        Expr::B(b) => w.push(if *b { 3 } else { 2 }),
        Expr::Local(s) => {
            w.push(4);
            put_uint(w, *s as u64);
        }
        Expr::Un(op, a) => {
            w.push(5);
            w.push(index_of(&UnOp::ALL, op));
            put_expr(w, a);
        }
        Expr::Bin(op, a, b) => {
            w.push(6);
            w.push(index_of(&BinOp::ALL, op));
            put_expr(w, a);
            put_expr(w, b);
        }
        Expr::Call(f, args) => {
            w.push(7);
            w.push(index_of(&Fun::ALL, f));
            put_uint(w, args.len() as u64);
            args.iter().for_each(|a| put_expr(w, a));
        }
        Expr::Select(c, a, b) => {
            w.push(8);
            put_expr(w, c);
            put_expr(w, a);
            put_expr(w, b);
        }
    }
}

pub fn decode(bytes: &[u8]) -> Result<Module, DecodeError> {
    let mut r = Reader { b: bytes, pos: 0 };
    if r.take(MAGIC.len())? != MAGIC {
        return r.fail("not stpr IR (magic)");
    }
    if r.byte()? != VERSION {
        return r.fail("unknown IR version");
    }
    let len = r.len()?;
    let at = r.pos;
    let object = std::str::from_utf8(r.take(len)?)
        .map_err(|_| DecodeError {
            offset: at,
            what: "object name is not UTF-8",
        })?
        .to_owned();
    let predicate = r.func()?;
    let bbox = match r.byte()? {
        0 => None,
        1 => Some(r.func()?),
        _ => return r.fail("bad bbox flag"),
    };
    if r.pos != bytes.len() {
        return r.fail("trailing bytes");
    }
    Ok(Module {
        object,
        predicate,
        bbox,
    })
}

struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn fail<T>(&self, what: &'static str) -> Result<T, DecodeError> {
        Err(DecodeError {
            offset: self.pos,
            what,
        })
    }
    fn byte(&mut self) -> Result<u8, DecodeError> {
        let Some(&v) = self.b.get(self.pos) else {
            return self.fail("unexpected end");
        };
        self.pos += 1;
        Ok(v)
    }
    fn take(&mut self, n: usize) -> Result<&[u8], DecodeError> {
        if self.b.len() - self.pos < n {
            return self.fail("unexpected end");
        }
        let s = &self.b[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn uint(&mut self) -> Result<u64, DecodeError> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = self.byte()?;
            v |= ((byte & 0x7f) as u64) << shift;
            if byte & 0x80 == 0 {
                return Ok(v);
            }
        }
        self.fail("integer longer than 64 bits")
    }
    /// A count of items that each take at least one byte: never more than what is left,
    /// so a hostile length cannot make us allocate.
    fn len(&mut self) -> Result<usize, DecodeError> {
        let v = self.uint()?;
        if v > (self.b.len() - self.pos) as u64 {
            return self.fail("length longer than the input");
        }
        Ok(v as usize)
    }
    fn u16(&mut self) -> Result<u16, DecodeError> {
        let v = self.uint()?;
        u16::try_from(v).or_else(|_| self.fail("slot or count above 65535"))
    }
    fn pick<T: Copy>(&mut self, all: &[T], what: &'static str) -> Result<T, DecodeError> {
        let i = self.byte()? as usize;
        match all.get(i) {
            Some(v) => Ok(*v),
            None => self.fail(what),
        }
    }
    fn ty(&mut self) -> Result<Ty, DecodeError> {
        self.pick(&[Ty::F64, Ty::I64, Ty::Bool], "unknown type")
    }
    fn func(&mut self) -> Result<Func, DecodeError> {
        let params = self.u16()?;
        let n = self.len()?;
        let mut locals = Vec::with_capacity(n);
        for _ in 0..n {
            locals.push(self.ty()?);
        }
        let body = self.stmts(0)?;
        Ok(Func {
            params,
            locals,
            body,
        })
    }
    fn deeper(&self, depth: usize) -> Result<usize, DecodeError> {
        if depth >= MAX_DECODE_DEPTH {
            return self.fail("nested too deeply");
        }
        Ok(depth + 1)
    }
    fn stmts(&mut self, depth: usize) -> Result<Vec<Stmt>, DecodeError> {
        let d = self.deeper(depth)?;
        let n = self.len()?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.stmt(d)?);
        }
        Ok(out)
    }
    fn stmt(&mut self, d: usize) -> Result<Stmt, DecodeError> {
        Ok(match self.byte()? {
            0 => Stmt::Set(self.u16()?, self.expr(d)?),
            1 => Stmt::If(self.expr(d)?, self.stmts(d)?, self.stmts(d)?),
            2 => Stmt::Block(self.stmts(d)?),
            3 => Stmt::Exit(
                u32::try_from(self.uint()?).or_else(|_| self.fail("exit depth too big"))?,
            ),
            4 => {
                let n = self.len()?;
                let mut es = Vec::with_capacity(n);
                for _ in 0..n {
                    es.push(self.expr(d)?);
                }
                Stmt::Return(Ret::Value(es))
            }
            5 => Stmt::Return(Ret::NotBool),
            6 => Stmt::Return(Ret::Raise(self.pick(&ErrKind::ALL, "unknown error kind")?)),
            _ => return self.fail("unknown statement tag"),
        })
    }
    fn expr(&mut self, depth: usize) -> Result<Expr, DecodeError> {
        let d = self.deeper(depth)?;
        Ok(match self.byte()? {
            0 => {
                let raw = self.take(8)?;
                let mut a = [0u8; 8];
                a.copy_from_slice(raw);
                Expr::F(f64::from_bits(u64::from_le_bytes(a)))
            }
            1 => {
                let z = self.uint()?;
                Expr::I(((z >> 1) as i64) ^ -((z & 1) as i64))
            }
            2 => Expr::B(false),
            3 => Expr::B(true),
            4 => Expr::Local(self.u16()?),
            5 => Expr::Un(
                self.pick(&UnOp::ALL, "unknown unary op")?,
                Box::new(self.expr(d)?),
            ),
            6 => {
                let op = self.pick(&BinOp::ALL, "unknown binary op")?;
                Expr::Bin(op, Box::new(self.expr(d)?), Box::new(self.expr(d)?))
            }
            7 => {
                let f = self.pick(&Fun::ALL, "unknown function")?;
                let n = self.len()?;
                let mut args = Vec::with_capacity(n);
                for _ in 0..n {
                    args.push(self.expr(d)?);
                }
                Expr::Call(f, args)
            }
            8 => Expr::Select(
                Box::new(self.expr(d)?),
                Box::new(self.expr(d)?),
                Box::new(self.expr(d)?),
            ),
            _ => return self.fail("unknown expression tag"),
        })
    }
}
