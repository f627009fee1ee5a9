//! Program execution over a box: statements made ready once ([`Node`]), run with
//! abstract locals (both branches of an unknown `if`, joined), facts known on each path,
//! and the verdict the returns reached give; [`Prepared`] hoists constant
//! subexpressions out for many boxes.

use std::collections::BTreeMap;

use super::domain::{AbstractValue, BoolInterval, FloatInterval, IntInterval};
use super::ops::{begin_cuts, cuts_seen, eval_prepared, expr, PreparedExpr};
use super::BoxVerdict;
use crate::{ErrKind, Expr, Func, Module, Ret, Slot, Stmt, Ty, UnOp};

/// What the returns reached so far may give.
#[derive(Default, Clone, Copy)]
struct Rets {
    t: bool,
    f: bool,
    /// A Python error or a non-bool: forbidden in stpr's point semantics.
    err: bool,
    /// A point this tier cannot answer (an int past i64, which Python would carry on
    /// with): its answer is the interpreter's, unknown here.
    unanswered: bool,
}

/// How facts ([`Facts`]) know an expression: its class among the predicate's
/// expressions (expressions that are [`Expr::same`] share one), and the class of the
/// expression with one `not` taken off (itself when there is none).
#[derive(Clone, Copy, Debug)]
struct Key {
    id: u32,
    inner: u32,
    negated: bool,
}

/// A statement made ready once for many boxes: what the evaluator needs to know about
/// it that does not depend on the box (which slots it reads and writes, which
/// expressions are the same) is worked out here, not on every box.
#[derive(Debug)]
enum Node {
    Set {
        slot: Slot,
        e: PreparedExpr,
        key: Key,
        /// [`read_mask`] of the expression.
        mask: u128,
        /// Does the expression read `slot` itself?
        reads_self: bool,
    },
    If {
        c: PreparedExpr,
        key: Key,
        /// The condition with one `not` taken off, when that is a local.
        local: Option<Slot>,
        mask: u128,
        then: Vec<Node>,
        other: Vec<Node>,
        /// [`written`] of both branches.
        written: u128,
    },
    Block {
        body: Vec<Node>,
        written: u128,
    },
    Exit(u32),
    /// `return` of one value (anything but a bool is an error).
    Return(PreparedExpr, Key),
    /// A return that is an error: a raise, a non-bool, or not one value; `false` when
    /// it is the tier's own limit (`IntOverflow`, `BadBox`), not Python's answer.
    Fails(bool),
}

/// Gives each expression the facts may compare a class: a structural hash buckets
/// them, [`Expr::same`] decides within a bucket.
#[derive(Default)]
struct Classes<'e> {
    buckets: BTreeMap<u64, Vec<(&'e Expr, u32)>>,
    next: u32,
}

/// A hash of the program `e` is: equal for expressions that are [`Expr::same`] (floats
/// by their bits).
fn shape_hash(e: &Expr) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut mix = |v: u64| h = (h ^ v).wrapping_mul(0x0100_0000_01b3);
    crate::visit_expr(e, &mut |x| match x {
        Expr::F(v) => mix(v.to_bits() ^ 1),
        Expr::I(v) => mix(*v as u64 ^ 2),
        Expr::B(v) => mix(u64::from(*v) ^ 3),
        Expr::Local(s) => mix(u64::from(*s) << 8 ^ 4),
        Expr::Un(op, _) => mix((*op as u64) << 8 ^ 5),
        Expr::Bin(op, _, _) => mix((*op as u64) << 8 ^ 6),
        Expr::Call(f, args) => mix((*f as u64) << 8 ^ (args.len() as u64) << 16 ^ 7),
        Expr::Select(..) => mix(8),
    });
    h
}

impl<'e> Classes<'e> {
    fn class(&mut self, e: &'e Expr) -> u32 {
        let bucket = self.buckets.entry(shape_hash(e)).or_default();
        if let Some(&(_, id)) = bucket.iter().find(|(x, _)| x.same(e)) {
            return id;
        }
        let id = self.next;
        self.next += 1;
        bucket.push((e, id));
        id
    }

    fn key(&mut self, e: &'e Expr) -> Key {
        let (inner, negated) = without_not(e);
        Key {
            id: self.class(e),
            inner: self.class(inner),
            negated,
        }
    }

    fn nodes(&mut self, body: &'e [Stmt]) -> Vec<Node> {
        body.iter()
            .map(|s| match s {
                Stmt::Set(slot, e) => Node::Set {
                    slot: *slot,
                    e: PreparedExpr::new(e),
                    key: self.key(e),
                    mask: read_mask(e),
                    reads_self: reads(e, *slot),
                },
                Stmt::If(c, a, b) => Node::If {
                    c: PreparedExpr::new(c),
                    key: self.key(c),
                    local: match without_not(c).0 {
                        Expr::Local(s) => Some(*s),
                        _ => None,
                    },
                    mask: read_mask(c),
                    then: self.nodes(a),
                    other: self.nodes(b),
                    written: written(a) | written(b),
                },
                Stmt::Block(b) => Node::Block {
                    body: self.nodes(b),
                    written: written(b),
                },
                Stmt::Exit(n) => Node::Exit(*n),
                Stmt::Return(Ret::Value(es)) if es.len() == 1 => {
                    Node::Return(PreparedExpr::new(&es[0]), self.key(&es[0]))
                }
                Stmt::Return(Ret::Raise(ErrKind::IntOverflow | ErrKind::BadBox)) => {
                    Node::Fails(false)
                }
                Stmt::Return(_) => Node::Fails(true),
            })
            .collect()
    }
}

/// `e` with one `not` taken off, and whether there was one.
fn without_not(e: &Expr) -> (&Expr, bool) {
    match e {
        Expr::Un(UnOp::Not, a) => (a, true),
        _ => (e, false),
    }
}

struct Flow {
    /// The locals when control may fall through, `None` when it cannot.
    next: Option<Vec<AbstractValue>>,
    /// `exits[n]`: locals when control may leave the n-th enclosing block.
    exits: Vec<Option<Vec<AbstractValue>>>,
}

/// Buffers kept across the boxes of a batch: the evaluator copies the locals and the
/// facts at every branch, and allocating each copy anew was ~13% of its native time.
#[derive(Default)]
struct Scratch {
    locals: Vec<Vec<AbstractValue>>,
    facts: Vec<Facts>,
}

impl Scratch {
    fn copy(&mut self, l: &[AbstractValue]) -> Vec<AbstractValue> {
        let mut v = self.locals.pop().unwrap_or_default();
        v.clear();
        v.extend_from_slice(l);
        v
    }

    fn give(&mut self, l: Option<Vec<AbstractValue>>) {
        if let Some(l) = l {
            self.locals.push(l);
        }
    }

    fn copy_facts(&mut self, f: &Facts) -> Facts {
        let mut c = self.facts.pop().unwrap_or_default();
        c.known.clear();
        c.known.extend_from_slice(&f.known);
        c.holds.clear();
        c.holds.extend_from_slice(&f.holds);
        c
    }

    fn join(
        &mut self,
        a: Option<Vec<AbstractValue>>,
        b: Option<Vec<AbstractValue>>,
    ) -> Option<Vec<AbstractValue>> {
        match (a, b) {
            (None, x) | (x, None) => x,
            (Some(mut a), Some(b)) => {
                for (x, y) in a.iter_mut().zip(&b) {
                    *x = AbstractValue::join(*x, *y);
                }
                self.locals.push(b);
                Some(a)
            }
        }
    }

    fn join_exits(
        &mut self,
        a: &mut Vec<Option<Vec<AbstractValue>>>,
        b: Vec<Option<Vec<AbstractValue>>>,
    ) {
        if a.len() < b.len() {
            a.resize(b.len(), None);
        }
        for (k, e) in b.into_iter().enumerate() {
            let cur = a[k].take();
            a[k] = self.join(cur, e);
        }
    }
}

/// What is known on the current path: conditions of the enclosing `if`s with the
/// branch taken, and locals that hold the value of an expression that has not been
/// invalidated since. Python's `a and b` lowers to "t = a; if t: t = b" (or to
/// "if a: return b else: return a"), so without this a False `b` under an unknown `a`
/// would still be Unknown; with it, the else branch knows `t` (and `a`) is False.
/// Expressions are known by their [`Key`] classes.
#[derive(Clone, Default)]
struct Facts {
    /// Bool expressions with their value on this path, and [`read_mask`] of each.
    known: Vec<(u32, bool, u128)>,
    /// `slot` was last set to this expression (which does not read it), and its mask.
    holds: Vec<(Slot, u32, u128)>,
}

fn reads(e: &Expr, slot: Slot) -> bool {
    let mut r = false;
    crate::visit_expr(e, &mut |x| r |= matches!(x, Expr::Local(s) if *s == slot));
    r
}

/// Bit `slot % 128` for every slot `e` reads: a set that may hold more than `e` reads,
/// never less, so forgetting by it forgets at least what it must.
fn read_mask(e: &Expr) -> u128 {
    let mut m = 0u128;
    crate::visit_expr(e, &mut |x| {
        if let Expr::Local(s) = x {
            m |= 1u128 << (*s % 128);
        }
    });
    m
}

/// Bit `slot % 128` for every slot any `Set` under `body` may write (like
/// [`read_mask`], a superset).
fn written(body: &[Stmt]) -> u128 {
    let mut m = 0u128;
    for s in body {
        match s {
            Stmt::Set(slot, _) => m |= 1u128 << (*slot % 128),
            Stmt::If(_, a, b) => m |= written(a) | written(b),
            Stmt::Block(b) => m |= written(b),
            _ => {}
        }
    }
    m
}

impl Facts {
    /// The value of the expression `key` names on this path, if a fact gives it.
    fn value_of(&self, key: Key) -> Option<bool> {
        self.known
            .iter()
            .find(|&&(f, _, _)| f == key.id || f == key.inner)
            .map(|&(f, v, _)| if f == key.id { v } else { v != key.negated })
    }

    /// `slot` changes: forget what read it or what it held.
    fn forget(&mut self, slot: Slot) {
        if self.known.is_empty() && self.holds.is_empty() {
            return;
        }
        let bit = 1u128 << (slot % 128);
        self.known.retain(|(_, _, m)| m & bit == 0);
        self.holds.retain(|(s, _, m)| *s != slot && m & bit == 0);
    }

    /// The slots of `mask` ([`written`]) change: forget what read or held any of them.
    fn forget_all(&mut self, mask: u128) {
        if mask == 0 || (self.known.is_empty() && self.holds.is_empty()) {
            return;
        }
        self.known.retain(|(_, _, m)| m & mask == 0);
        self.holds
            .retain(|(s, _, m)| mask & (1u128 << (*s % 128)) == 0 && m & mask == 0);
    }

    /// The bool locals known to equal the condition `key` (with one `not` taken off:
    /// `local`) or its negation where the condition is `v`.
    fn refine(&self, key: Key, local: Option<Slot>, v: bool, locals: &mut [AbstractValue]) {
        let mut refine = |slot: Slot, val: bool| {
            if let Some(AbstractValue::B(_)) = locals.get(slot as usize) {
                locals[slot as usize] = AbstractValue::B(BoolInterval::point(val));
            }
        };
        if let Some(s) = local {
            refine(s, v != key.negated);
        }
        for &(slot, e, _) in &self.holds {
            if e == key.id {
                refine(slot, v);
            } else if e == key.inner {
                refine(slot, v != key.negated);
            }
        }
    }
}

/// The evaluation of one box: what its returns give, and the buffers it reuses.
struct BoxExecution<'s> {
    rets: Rets,
    scratch: &'s mut Scratch,
}

/// `e`'s values, or the one a fact gives it on this path.
fn eval_known(
    e: &PreparedExpr,
    key: Key,
    locals: &[AbstractValue],
    facts: &Facts,
) -> AbstractValue {
    match facts.value_of(key) {
        Some(v) => AbstractValue::B(BoolInterval::point(v)),
        None => eval_prepared(e, locals),
    }
}

impl BoxExecution<'_> {
    fn stmts(&mut self, body: &[Node], locals: Vec<AbstractValue>, mut facts: Facts) -> Flow {
        let mut cur = Some(locals);
        let mut exits: Vec<Option<Vec<AbstractValue>>> = Vec::new();
        for s in body {
            let Some(mut l) = cur.take() else { break };
            match s {
                Node::Set {
                    slot,
                    e,
                    key,
                    mask,
                    reads_self,
                } => {
                    let v = eval_known(e, *key, &l, &facts);
                    if let Some(x) = l.get_mut(*slot as usize) {
                        *x = v;
                    }
                    facts.forget(*slot);
                    // Only bool locals are ever refined by a branch: track only those.
                    if matches!(l.get(*slot as usize), Some(AbstractValue::B(_))) && !reads_self {
                        facts.holds.push((*slot, key.id, *mask));
                    }
                    cur = Some(l);
                }
                Node::If {
                    c,
                    key,
                    local,
                    mask,
                    then,
                    other,
                    written,
                } => {
                    let cv = eval_known(c, *key, &l, &facts).b();
                    let mut next = None;
                    let mut arm =
                        |run: &mut Self, body: &[Node], v: bool, mut locals: Vec<AbstractValue>| {
                            facts.refine(*key, *local, v, &mut locals);
                            let fl = if body.is_empty() {
                                // Nothing runs: only what the condition says of the locals.
                                Flow {
                                    next: Some(locals),
                                    exits: Vec::new(),
                                }
                            } else {
                                let mut fa = run.scratch.copy_facts(&facts);
                                fa.known.push((key.id, v, *mask));
                                run.stmts(body, locals, fa)
                            };
                            next = run.scratch.join(next.take(), fl.next);
                            run.scratch.join_exits(&mut exits, fl.exits);
                        };
                    match (cv.t, cv.f) {
                        (true, true) => {
                            let copy = self.scratch.copy(&l);
                            arm(self, then, true, copy);
                            arm(self, other, false, l);
                        }
                        (true, false) => arm(self, then, true, l),
                        (false, true) => arm(self, other, false, l),
                        (false, false) => self.scratch.give(Some(l)),
                    }
                    // What the branches wrote is no longer known after them.
                    facts.forget_all(*written);
                    cur = next;
                }
                Node::Block { body, written } => {
                    let inner = self.scratch.copy_facts(&facts);
                    let mut fl = self.stmts(body, l, inner);
                    let mut next = fl.next;
                    if !fl.exits.is_empty() {
                        next = self.scratch.join(next, fl.exits.remove(0));
                    }
                    self.scratch.join_exits(&mut exits, fl.exits);
                    facts.forget_all(*written);
                    cur = next;
                }
                Node::Exit(n) => {
                    let mut e = vec![None; *n as usize + 1];
                    e[*n as usize] = Some(l);
                    self.scratch.join_exits(&mut exits, e);
                }
                Node::Return(e, key) => {
                    match eval_known(e, *key, &l, &facts) {
                        AbstractValue::B(b) => {
                            self.rets.t |= b.t;
                            self.rets.f |= b.f;
                        }
                        _ => self.rets.err = true,
                    }
                    self.scratch.give(Some(l));
                }
                Node::Fails(python) => {
                    if *python {
                        self.rets.err = true;
                    } else {
                        self.rets.unanswered = true;
                    }
                    self.scratch.give(Some(l));
                }
            }
        }
        self.scratch.facts.push(facts);
        Flow { next: cur, exits }
    }
}

fn initial_locals(f: &Func) -> Vec<AbstractValue> {
    f.locals
        .iter()
        .map(|t| match t {
            Ty::F64 => AbstractValue::F(FloatInterval::point(0.0)),
            Ty::I64 => AbstractValue::I(IntInterval { lo: 0, hi: 0 }),
            Ty::Bool => AbstractValue::B(BoolInterval::point(false)),
        })
        .collect()
}

/// Runs `body` from `locals` with the parameters set to `params`.
fn run(
    body: &[Node],
    locals: &[AbstractValue],
    params: &[FloatInterval],
    scratch: &mut Scratch,
) -> Rets {
    let mut l = scratch.copy(locals);
    for (l, p) in l.iter_mut().zip(params) {
        *l = AbstractValue::F(*p);
    }
    let facts = scratch.copy_facts(&Facts::default());
    let mut r = BoxExecution {
        rets: Rets::default(),
        scratch,
    };
    let fl = r.stmts(body, l, facts);
    let mut rets = r.rets;
    // Falling off the end (or an exit past every block) returns None: not a bool.
    if fl.next.is_some() || fl.exits.iter().any(|e| e.is_some()) {
        rets.err = true;
    }
    scratch.give(fl.next);
    for e in fl.exits {
        scratch.give(e);
    }
    rets
}

/// How a box's verdict reads an error point (a raise or a non-bool).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorPoints {
    /// As neither answer: Forbidden means every point returns True (what a proved
    /// fast path needs, since it stands in for each point's own verdict).
    Unknown,
    /// As forbidden, as stpr counts them: Forbidden means no point returns False
    /// (each returns True or raises), so a barrier of errors blocks (what planning
    /// needs).
    Forbidden,
}

fn verdict(r: Rets, errors: ErrorPoints) -> BoxVerdict {
    let errors_forbid = errors == ErrorPoints::Forbidden;
    match r {
        Rets {
            f: false,
            unanswered: false,
            t,
            err,
        } if (t && !err) || (err && errors_forbid) => BoxVerdict::Forbidden,
        Rets {
            t: false,
            f: true,
            err: false,
            unanswered: false,
        } => BoxVerdict::Allowed,
        _ => BoxVerdict::Unknown,
    }
}

/// Straddling atan2 calls whose side a partitioned run chooses (2^3 runs at most).
const MAX_CUT_CHOICES: u32 = 3;

/// The verdict of one run, and when that is Unknown and some atan2 call straddled its
/// branch cut, the join of the runs over every choice of side for the first
/// [`MAX_CUT_CHOICES`] such calls (later ones take both). Sound: a point of the box
/// takes one side at each straddling call it meets, and the run that makes those
/// choices holds its value at every step; the choices a run meets depend only on the
/// choices made before them, so some run makes the point's choices. A box whose cells
/// straddle the cut then gets the two narrow angle ranges near -pi and pi, not all of
/// [-pi, pi].
fn partitioned(
    body: &[Node],
    locals: &[AbstractValue],
    params: &[FloatInterval],
    scratch: &mut Scratch,
    errors: ErrorPoints,
) -> BoxVerdict {
    begin_cuts(0, 0);
    let first = run(body, locals, params, scratch);
    let straddled = cuts_seen();
    let v = verdict(first, errors);
    if v != BoxVerdict::Unknown || straddled == 0 {
        return v;
    }
    let width = straddled.min(MAX_CUT_CHOICES);
    let mut all = Rets::default();
    for bits in 0..1u32 << width {
        begin_cuts(bits, width);
        let r = run(body, locals, params, scratch);
        all = Rets {
            t: all.t || r.t,
            f: all.f || r.f,
            err: all.err || r.err,
            unanswered: all.unanswered || r.unanswered,
        };
        if all.t && all.f {
            break;
        }
    }
    begin_cuts(0, 0);
    verdict(all, errors)
}

fn box_params(b: [f64; 6]) -> Option<[FloatInterval; 3]> {
    let axes = [(b[0], b[1]), (b[2], b[3]), (b[4], b[5])];
    if axes
        .iter()
        .any(|&(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo <= hi))
    {
        return None;
    }
    Some(axes.map(|(lo, hi)| FloatInterval::new(lo, hi)))
}

/// The predicate of `m` over the box `[x.0, x.1] × [y.0, y.1] × [z.0, z.1]`.
///
/// A box with a NaN or infinite bound, or with `lo > hi` on an axis, is [`BoxVerdict::Unknown`].
pub fn eval_box(m: &Module, x: (f64, f64), y: (f64, f64), z: (f64, f64)) -> BoxVerdict {
    match box_params([x.0, x.1, y.0, y.1, z.0, z.1]) {
        Some(p) => {
            let f = &m.predicate;
            let body = Classes::default().nodes(&f.body);
            partitioned(
                &body,
                &initial_locals(f),
                &p,
                &mut Scratch::default(),
                ErrorPoints::Unknown,
            )
        }
        None => BoxVerdict::Unknown,
    }
}

/// [`eval_box`] with the box as `[xmin, xmax, ymin, ymax, zmin, zmax]`.
pub fn eval_bounds(m: &Module, b: [f64; 6]) -> BoxVerdict {
    eval_box(m, (b[0], b[1]), (b[2], b[3]), (b[4], b[5]))
}

/// A predicate ready for many boxes. LLMs compute a camera's axes or a zone's radius
/// from constants on every call (`math.cos(math.radians(225))`), and a box query would
/// redo that interval arithmetic for every box: each maximal subexpression that reads
/// no local or parameter is evaluated once, here, into a local slot of its own, and
/// replaced by a read of it. The expressions are pure and total, so the value is the
/// same wherever they stood; every box then starts from those locals. What the
/// evaluator needs to know of the statements is worked out here too ([`Node`]).
pub struct Prepared {
    body: Vec<Node>,
    locals: Vec<AbstractValue>,
    hoisted: usize,
}

fn reads_nothing(e: &Expr) -> bool {
    let mut closed = true;
    crate::visit_expr(e, &mut |x| closed &= !matches!(x, Expr::Local(_)));
    closed
}
/// Replaces the maximal closed subexpressions of `e` by new locals (at most `room` more).
fn hoist(e: &mut Expr, tys: &mut Vec<Ty>, vals: &mut Vec<AbstractValue>, room: usize) {
    if matches!(e, Expr::F(_) | Expr::I(_) | Expr::B(_) | Expr::Local(_)) {
        return;
    }
    if reads_nothing(e) && vals.len() < room {
        let v = expr(e, &[]);
        tys.push(match v {
            AbstractValue::F(_) => Ty::F64,
            AbstractValue::I(_) => Ty::I64,
            AbstractValue::B(_) => Ty::Bool,
        });
        *e = Expr::Local((tys.len() - 1) as Slot);
        vals.push(v);
        return;
    }
    match e {
        Expr::Un(_, a) => hoist(a, tys, vals, room),
        Expr::Bin(_, a, b) => {
            hoist(a, tys, vals, room);
            hoist(b, tys, vals, room);
        }
        Expr::Call(_, args) => args.iter_mut().for_each(|a| hoist(a, tys, vals, room)),
        Expr::Select(c, a, b) => {
            hoist(c, tys, vals, room);
            hoist(a, tys, vals, room);
            hoist(b, tys, vals, room);
        }
        _ => {}
    }
}

fn hoist_stmts(body: &mut [Stmt], tys: &mut Vec<Ty>, vals: &mut Vec<AbstractValue>, room: usize) {
    for s in body {
        match s {
            Stmt::Set(_, e) => hoist(e, tys, vals, room),
            Stmt::If(c, a, b) => {
                hoist(c, tys, vals, room);
                hoist_stmts(a, tys, vals, room);
                hoist_stmts(b, tys, vals, room);
            }
            Stmt::Block(b) => hoist_stmts(b, tys, vals, room),
            Stmt::Return(Ret::Value(es)) => es.iter_mut().for_each(|e| hoist(e, tys, vals, room)),
            Stmt::Exit(_) | Stmt::Return(_) => {}
        }
    }
}

impl Prepared {
    /// Hoists and evaluates `module`'s constant subexpressions.
    pub fn new(mut module: Module) -> Prepared {
        let f = &mut module.predicate;
        let mut tys = f.locals.clone();
        let mut vals = Vec::new();
        // Slots are u16: never hoist past them.
        let room = (Slot::MAX as usize).saturating_sub(tys.len());
        hoist_stmts(&mut f.body, &mut tys, &mut vals, room);
        f.locals = tys;
        let mut locals = initial_locals(f);
        let hoisted = vals.len();
        let first = locals.len() - hoisted;
        for (l, v) in locals[first..].iter_mut().zip(vals) {
            *l = v;
        }
        Prepared {
            body: Classes::default().nodes(&f.body),
            locals,
            hoisted,
        }
    }

    /// How many constant subexpressions were hoisted.
    pub fn hoisted(&self) -> usize {
        self.hoisted
    }

    /// [`eval_bounds`] on this predicate.
    pub fn eval_bounds(&self, b: [f64; 6]) -> BoxVerdict {
        self.eval_in(b, &mut Scratch::default())
    }

    /// The verdict of each box in turn, error points read as `errors` says, reusing
    /// the evaluator's buffers.
    pub fn verdicts<'p>(
        &'p self,
        boxes: impl IntoIterator<Item = [f64; 6]> + 'p,
        errors: ErrorPoints,
    ) -> impl Iterator<Item = BoxVerdict> + 'p {
        let mut scratch = Scratch::default();
        boxes
            .into_iter()
            .map(move |b| self.eval_with(b, &mut scratch, errors))
    }

    fn eval_in(&self, b: [f64; 6], scratch: &mut Scratch) -> BoxVerdict {
        self.eval_with(b, scratch, ErrorPoints::Unknown)
    }

    fn eval_with(&self, b: [f64; 6], scratch: &mut Scratch, errors: ErrorPoints) -> BoxVerdict {
        match box_params(b) {
            Some(p) => partitioned(&self.body, &self.locals, &p, scratch, errors),
            None => BoxVerdict::Unknown,
        }
    }
}
