//! Expressions: [`Gen::expr`] in one lane (scalar Wasm) and, for what [`pairable`]
//! lets through, in two (`v128`); squaring as a multiply, `exp` inline.
//!
//! [`pairable`]: super::pairable

use stpr_ir::{BinOp, Expr, Fun, UnOp};
use wasm_encoder::{InstructionSink, ValType};

use super::emit::Gen;
use super::ops::{binop, splat};
use super::Lanes;

impl Gen<'_> {
    pub(super) fn expr(&mut self, s: &mut InstructionSink, e: &Expr) {
        // libm's pow returns x * x for y == 2 (after its 1 and NaN cases, which x * x
        // gives too): the same value without the call.
        if let Some(base) = e.squared() {
            let t = self.scratch(match self.lanes {
                Lanes::One => ValType::F64,
                Lanes::Two => ValType::V128,
            });
            self.expr(s, base);
            s.local_tee(t).local_get(t);
            return self.arith(s, BinOp::FMul);
        }
        if let Expr::Call(Fun::Exp, args) = e {
            if let [x] = args.as_slice() {
                self.expr(s, x);
                return match self.lanes {
                    Lanes::One => self.exp(s),
                    Lanes::Two => self.exp_two_lanes(s),
                };
            }
        }
        if self.lanes == Lanes::Two {
            return self.expr2(s, e);
        }
        match e {
            Expr::F(v) => {
                s.f64_const((*v).into());
            }
            Expr::I(v) => {
                s.i64_const(*v);
            }
            Expr::B(b) => {
                s.i32_const(*b as i32);
            }
            Expr::Local(l) => {
                s.local_get(self.base + *l as u32);
            }
            Expr::Un(op, a) => self.unop(s, *op, a),
            Expr::Bin(op, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                binop(s, *op);
            }
            Expr::Call(f, args) => {
                for a in args {
                    self.expr(s, a);
                }
                let idx = self.funs.iter().position(|g| g == f).unwrap_or(0);
                s.call(idx as u32);
            }
            Expr::Select(c, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                self.expr(s, c);
                s.select();
            }
        }
    }

    fn unop(&mut self, s: &mut InstructionSink, op: UnOp, a: &Expr) {
        if op == UnOp::INeg {
            s.i64_const(0);
            self.expr(s, a);
            s.i64_sub();
            return;
        }
        self.expr(s, a);
        match op {
            UnOp::FNeg => s.f64_neg(),
            UnOp::FAbs => s.f64_abs(),
            UnOp::FSqrt => s.f64_sqrt(),
            UnOp::FFloor => s.f64_floor(),
            UnOp::FCeil => s.f64_ceil(),
            UnOp::FTrunc => s.f64_trunc(),
            UnOp::FNearest => s.f64_nearest(),
            UnOp::FIsNan => {
                let t = self.scratch(ValType::F64);
                s.local_tee(t).local_get(t).f64_ne()
            }
            UnOp::FIsInf => s.f64_abs().f64_const(f64::INFINITY.into()).f64_eq(),
            UnOp::FIsFinite => s.f64_abs().f64_const(f64::INFINITY.into()).f64_lt(),
            UnOp::IToF => s.f64_convert_i64_s(),
            // Saturating: never traps; the lowering checked the range before.
            UnOp::FToI => s.i64_trunc_sat_f64_s(),
            UnOp::IAbs => {
                let t = self.scratch(ValType::I64);
                s.local_set(t)
                    .i64_const(0)
                    .local_get(t)
                    .i64_sub()
                    .local_get(t);
                s.local_get(t).i64_const(0).i64_lt_s().select()
            }
            UnOp::BToI => s.i64_extend_i32_u(),
            UnOp::Not => s.i32_eqz(),
            UnOp::INeg => s,
        };
    }

    /// [`Gen::expr`] in two lanes: the same operation on both, as `v128` instructions
    /// with the same per-lane result. Only for what [`pairable`] lets through.
    ///
    /// [`pairable`]: super::pairable
    fn expr2(&mut self, s: &mut InstructionSink, e: &Expr) {
        match e {
            Expr::F(v) => {
                s.v128_const(splat(v.to_bits()));
            }
            Expr::I(v) => {
                s.v128_const(splat(*v as u64));
            }
            Expr::B(b) => {
                s.v128_const(if *b { -1 } else { 0 });
            }
            Expr::Local(l) => {
                s.local_get(self.base + *l as u32);
            }
            Expr::Un(op, a) => {
                self.expr(s, a);
                self.unop2(s, *op);
            }
            Expr::Bin(op, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                self.binop2(s, *op);
            }
            // Refused by `pairable` (but exp and squaring, which `expr` emits):
            // calls out of the module (and the int/float conversions) would go lane
            // by lane, at more fuel a point than the one-point pass. Never emitted; a
            // trap, not an answer, if it were.
            Expr::Call(..) => {
                debug_assert!(false, "a call in the two-lane pass");
                s.unreachable();
            }
            Expr::Select(c, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                self.expr(s, c);
                s.v128_bitselect();
            }
        }
    }

    fn unop2(&mut self, s: &mut InstructionSink, op: UnOp) {
        match op {
            UnOp::FNeg => s.f64x2_neg(),
            UnOp::FAbs => s.f64x2_abs(),
            UnOp::FSqrt => s.f64x2_sqrt(),
            UnOp::FFloor => s.f64x2_floor(),
            UnOp::FCeil => s.f64x2_ceil(),
            UnOp::FTrunc => s.f64x2_trunc(),
            UnOp::FNearest => s.f64x2_nearest(),
            UnOp::FIsNan => {
                let t = self.scratch(ValType::V128);
                s.local_tee(t).local_get(t).f64x2_ne()
            }
            UnOp::FIsInf => s
                .f64x2_abs()
                .v128_const(splat(f64::INFINITY.to_bits()))
                .f64x2_eq(),
            UnOp::FIsFinite => s
                .f64x2_abs()
                .v128_const(splat(f64::INFINITY.to_bits()))
                .f64x2_lt(),
            // Both wrap, as the scalar forms (0 - a; i64::MIN stays itself).
            UnOp::INeg => s.i64x2_neg(),
            UnOp::IAbs => s.i64x2_abs(),
            // A true lane is -1: negated, 1.
            UnOp::BToI => s.i64x2_neg(),
            UnOp::Not => s.v128_not(),
            // No i64 <-> f64 conversion in Wasm's v128: refused by `pairable`.
            UnOp::IToF | UnOp::FToI => {
                debug_assert!(false, "an int/float conversion in the two-lane pass");
                s.unreachable()
            }
        };
    }

    fn binop2(&mut self, s: &mut InstructionSink, op: BinOp) {
        use BinOp::*;
        match op {
            FAdd => s.f64x2_add(),
            FSub => s.f64x2_sub(),
            FMul => s.f64x2_mul(),
            FDiv => s.f64x2_div(),
            // copysign(a, b): b's sign bit, a's other bits.
            FCopysign => {
                let (a, b) = (self.scratch(ValType::V128), self.scratch(ValType::V128));
                s.local_set(b).local_set(a).local_get(b).local_get(a);
                s.v128_const(splat(1 << 63)).v128_bitselect()
            }
            FEq => s.f64x2_eq(),
            FNe => s.f64x2_ne(),
            FLt => s.f64x2_lt(),
            FLe => s.f64x2_le(),
            FGt => s.f64x2_gt(),
            FGe => s.f64x2_ge(),
            IAdd => s.i64x2_add(),
            ISub => s.i64x2_sub(),
            IMul => s.i64x2_mul(),
            IEq => s.i64x2_eq(),
            INe => s.i64x2_ne(),
            ILt => s.i64x2_lt_s(),
            ILe => s.i64x2_le_s(),
            IGt => s.i64x2_gt_s(),
            IGe => s.i64x2_ge_s(),
            BAnd => s.v128_and(),
            BOr => s.v128_or(),
            BEq => s.i64x2_eq(),
        };
    }
}
