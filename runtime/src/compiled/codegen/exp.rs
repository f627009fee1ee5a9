//! The inline `exp`: the operations of `stpr_ir::exp`, one for one and in the same
//! order (so the same bits), with its table at [`EXP_TABLE_OFFSET`]; in one lane with
//! three early exits, in two lanes with selects instead.

use stpr_ir::exp as E;
use stpr_ir::BinOp;
use wasm_encoder::{BlockType, InstructionSink, MemArg, ValType};

use super::emit::Gen;
use super::ops::{binop, lane_bytes, splat};
use super::{Lanes, EXP_TABLE_OFFSET};

impl Gen<'_> {
    /// `stpr_ir::exp::exp` of the f64 on the stack, the same operations in the same
    /// order (so the same bits), straight-line but for its three early exits.
    pub(super) fn exp(&mut self, s: &mut InstructionSink) {
        let f = |v: f64| wasm_encoder::Ieee64::from(v);
        let (x, kf, r, r2, y) = (
            self.scratch(ValType::F64),
            self.scratch(ValType::F64),
            self.scratch(ValType::F64),
            self.scratch(ValType::F64),
            self.scratch(ValType::F64),
        );
        let (k, e) = (self.scratch(ValType::I64), self.scratch(ValType::I64));
        let at = self.scratch(ValType::I32);
        let table = |offset: u64| MemArg {
            offset: EXP_TABLE_OFFSET as u64 + offset,
            align: 3,
            memory_index: 0,
        };
        s.local_set(x);
        s.block(BlockType::Result(ValType::F64));
        // NaN: itself; over OVER: inf; under UNDER: 0.
        s.local_get(x)
            .local_get(x)
            .local_get(x)
            .f64_ne()
            .br_if(0)
            .drop();
        s.f64_const(f(f64::INFINITY))
            .local_get(x)
            .f64_const(f(E::OVER))
            .f64_gt()
            .br_if(0)
            .drop();
        s.f64_const(f(0.0))
            .local_get(x)
            .f64_const(f(E::UNDER))
            .f64_lt()
            .br_if(0)
            .drop();
        // k = bits(t) - bits(SHIFT)
        self.exp_reduce(s, x, y, kf);
        s.local_get(y)
            .i64_reinterpret_f64()
            .i64_const(E::SHIFT.to_bits() as i64)
            .i64_sub()
            .local_tee(k);
        // at = (k & 127) * 16
        s.i64_const(127)
            .i64_and()
            .i32_wrap_i64()
            .i32_const(4)
            .i32_shl()
            .local_set(at);
        let high = |s: &mut InstructionSink| {
            s.local_get(at).f64_load(table(0));
        };
        let low = |s: &mut InstructionSink| {
            s.local_get(at).f64_load(table(8));
        };
        self.exp_polynomial(s, [x, kf, r, r2, y], &high, &low);
        // e = k >> 7, then y * 2^e in one or two exact steps and one rounding.
        s.local_get(k).i64_const(7).i64_shr_s().local_set(e);
        let pow2 = |s: &mut InstructionSink, bias: i64| {
            s.local_get(e)
                .i64_const(bias + 1023)
                .i64_add()
                .i64_const(52)
                .i64_shl()
                .f64_reinterpret_i64();
        };
        s.local_get(e).i64_const(1020).i64_gt_s();
        s.if_(BlockType::Result(ValType::F64));
        s.local_get(y);
        pow2(s, -2);
        s.f64_mul().f64_const(f(4.0)).f64_mul();
        s.else_();
        s.local_get(e).i64_const(-1020).i64_lt_s();
        s.if_(BlockType::Result(ValType::F64));
        s.local_get(y);
        pow2(s, 1000);
        s.f64_mul()
            .f64_const(f(f64::from_bits(((1023 - 1000) as u64) << 52)))
            .f64_mul();
        s.else_();
        s.local_get(y);
        pow2(s, 0);
        s.f64_mul();
        s.end().end();
        s.end();
    }

    /// [`Gen::exp`] in two lanes: the same operations lane by lane (so the same bits),
    /// with its branches made selects: both lanes run the main path (nothing there
    /// can trap: the table index is masked to 0..127), the scaling's split of 2^e and
    /// the special cases (NaN, overflow, underflow) are picked per lane.
    pub(super) fn exp_two_lanes(&mut self, s: &mut InstructionSink) {
        let c = |v: f64| splat(v.to_bits());
        let [x, kf, r, r2, y, k, e, lanes] = [(); 8].map(|_| self.scratch(ValType::V128));
        let at = self.scratch(ValType::I32);
        let table = MemArg {
            offset: EXP_TABLE_OFFSET as u64,
            align: 4,
            memory_index: 0,
        };
        s.local_set(x);
        // k = bits(t) - bits(SHIFT)
        self.exp_reduce(s, x, y, kf);
        s.local_get(y)
            .v128_const(splat(E::SHIFT.to_bits()))
            .i64x2_sub()
            .local_set(k);
        // (th, tl) of each lane's entry (k & 127), one 16-byte load per lane, then
        // the two highs in one vector (`lanes`) and the two lows in the other (`y`).
        for lane in 0..2u8 {
            s.local_get(k)
                .i64x2_extract_lane(lane)
                .i32_wrap_i64()
                .i32_const(127)
                .i32_and()
                .i32_const(4)
                .i32_shl()
                .local_set(at);
            s.local_get(at).v128_load(table);
            s.local_set(if lane == 0 { lanes } else { y });
        }
        s.local_get(lanes)
            .local_get(y)
            .i8x16_shuffle(lane_bytes(8, 24));
        s.local_get(lanes)
            .local_get(y)
            .i8x16_shuffle(lane_bytes(0, 16))
            .local_set(lanes);
        // The lows into `y`; `lanes` holds the highs.
        s.local_set(y);
        // `y` holds the lows until the polynomial's value replaces them.
        let high = |s: &mut InstructionSink| {
            s.local_get(lanes);
        };
        let low = |s: &mut InstructionSink| {
            s.local_get(y);
        };
        self.exp_polynomial(s, [x, kf, r, r2, y], &high, &low);
        // e = k >> 7, then y * 2^e as the scalar form scales: (y * 2^(e - d)) * 2^d
        // with d = 2 above e = 1020, -1000 below -1020, else 0 (times 1.0: exact).
        s.local_get(k).i32_const(7).i64x2_shr_s().local_set(e);
        s.v128_const(splat(2))
            .v128_const(splat(-1000i64 as u64))
            .v128_const(0)
            .local_get(e)
            .v128_const(splat(-1020i64 as u64))
            .i64x2_lt_s()
            .v128_bitselect()
            .local_get(e)
            .v128_const(splat(1020))
            .i64x2_gt_s()
            .v128_bitselect()
            .local_set(kf); // d (kf is not needed any more)
        let pow2 = |s: &mut InstructionSink| {
            s.v128_const(splat(1023))
                .i64x2_add()
                .i32_const(52)
                .i64x2_shl();
        };
        s.local_get(y).local_get(e).local_get(kf).i64x2_sub();
        pow2(s);
        s.f64x2_mul().local_get(kf);
        pow2(s);
        s.f64x2_mul();
        // NaN: itself; over OVER: inf; under UNDER: 0 (the scalar form's early exits).
        s.local_set(y);
        s.v128_const(0)
            .local_get(y)
            .local_get(x)
            .v128_const(c(E::UNDER))
            .f64x2_lt()
            .v128_bitselect();
        s.local_set(y);
        s.v128_const(c(f64::INFINITY))
            .local_get(y)
            .local_get(x)
            .v128_const(c(E::OVER))
            .f64x2_gt()
            .v128_bitselect();
        s.local_set(y);
        s.local_get(x)
            .local_get(y)
            .local_get(x)
            .local_get(x)
            .f64x2_ne()
            .v128_bitselect();
    }

    /// An f64 constant, or two copies in two lanes.
    fn float(&self, s: &mut InstructionSink, v: f64) {
        match self.lanes {
            Lanes::One => s.f64_const(v.into()),
            Lanes::Two => s.v128_const(splat(v.to_bits())),
        };
    }

    /// `+`, `-` or `*` (`op`) of f64s, or of f64x2 lanes.
    pub(super) fn arith(&self, s: &mut InstructionSink, op: BinOp) {
        match (self.lanes, op) {
            (Lanes::One, _) => binop(s, op),
            (Lanes::Two, BinOp::FAdd) => {
                s.f64x2_add();
            }
            (Lanes::Two, BinOp::FSub) => {
                s.f64x2_sub();
            }
            (Lanes::Two, BinOp::FMul) => {
                s.f64x2_mul();
            }
            (Lanes::Two, _) => {
                debug_assert!(false, "arith is + - * only");
                s.unreachable();
            }
        }
    }

    /// `exp`'s first step in either pass: `t = x * INV + SHIFT` into `y`, and
    /// `kf = t - SHIFT` (k rounded, as a float).
    fn exp_reduce(&self, s: &mut InstructionSink, x: u32, y: u32, kf: u32) {
        use BinOp::{FAdd, FMul, FSub};
        s.local_get(x);
        self.float(s, E::INV_LN2_128);
        self.arith(s, FMul);
        self.float(s, E::SHIFT);
        self.arith(s, FAdd);
        s.local_tee(y);
        self.float(s, E::SHIFT);
        self.arith(s, FSub);
        s.local_set(kf);
    }

    /// `exp`'s core in either pass, into `y`: `r = (x - kf * HI) - kf * LO`, then
    /// `th + (tl + th * p)` with `p = r + (r2 * (C2 + r * C3) + (r2 * r2) * (C4 + r *
    /// C5))`; `high` and `low` push the table entry's two parts.
    fn exp_polynomial(
        &self,
        s: &mut InstructionSink,
        [x, kf, r, r2, y]: [u32; 5],
        high: &dyn Fn(&mut InstructionSink),
        low: &dyn Fn(&mut InstructionSink),
    ) {
        use BinOp::{FAdd, FMul, FSub};
        s.local_get(x).local_get(kf);
        self.float(s, E::LN2_128_HI);
        self.arith(s, FMul);
        self.arith(s, FSub);
        s.local_get(kf);
        self.float(s, E::LN2_128_LO);
        self.arith(s, FMul);
        self.arith(s, FSub);
        s.local_set(r);
        high(s);
        low(s);
        high(s);
        s.local_get(r);
        s.local_get(r).local_get(r);
        self.arith(s, FMul);
        s.local_tee(r2);
        // C2 + r * C3, times r2
        self.float(s, E::C2);
        s.local_get(r);
        self.float(s, E::C3);
        self.arith(s, FMul);
        self.arith(s, FAdd);
        self.arith(s, FMul);
        // (r2 * r2) * (C4 + r * C5)
        s.local_get(r2).local_get(r2);
        self.arith(s, FMul);
        self.float(s, E::C4);
        s.local_get(r);
        self.float(s, E::C5);
        self.arith(s, FMul);
        self.arith(s, FAdd);
        self.arith(s, FMul);
        // p, then th * p, tl + it, th + that
        self.arith(s, FAdd);
        self.arith(s, FAdd);
        self.arith(s, FMul);
        self.arith(s, FAdd);
        self.arith(s, FAdd);
        s.local_set(y);
    }
}
