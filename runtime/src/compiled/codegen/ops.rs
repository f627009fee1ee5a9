//! Operator helpers: the scalar Wasm instruction of each IR binary operator, and the
//! `v128` constants and shuffles of the two-lane pass.

use stpr_ir::BinOp;
use wasm_encoder::InstructionSink;

pub(super) fn binop(s: &mut InstructionSink, op: BinOp) {
    use BinOp::*;
    match op {
        FAdd => s.f64_add(),
        FSub => s.f64_sub(),
        FMul => s.f64_mul(),
        FDiv => s.f64_div(),
        FCopysign => s.f64_copysign(),
        FEq => s.f64_eq(),
        FNe => s.f64_ne(),
        FLt => s.f64_lt(),
        FLe => s.f64_le(),
        FGt => s.f64_gt(),
        FGe => s.f64_ge(),
        IAdd => s.i64_add(),
        ISub => s.i64_sub(),
        IMul => s.i64_mul(),
        IEq => s.i64_eq(),
        INe => s.i64_ne(),
        ILt => s.i64_lt_s(),
        ILe => s.i64_le_s(),
        IGt => s.i64_gt_s(),
        IGe => s.i64_ge_s(),
        BAnd => s.i32_and(),
        BOr => s.i32_or(),
        BEq => s.i32_eq(),
    };
}

/// The `i8x16.shuffle` lanes of a `v128` made of the 8 bytes at `a` and the 8 bytes
/// at `b` of its two operands' 32 (the second operand's bytes are 16..32).
pub(super) fn lane_bytes(a: u8, b: u8) -> [u8; 16] {
    std::array::from_fn(|i| if i < 8 { a + i as u8 } else { b + i as u8 - 8 })
}

/// Two copies of `bits`, one per 64-bit lane.
pub(super) fn splat(bits: u64) -> i128 {
    ((bits as u128) << 64 | bits as u128) as i128
}

pub(super) trait DropNothing {
    fn drop_nothing(&mut self);
}
impl DropNothing for InstructionSink<'_> {
    fn drop_nothing(&mut self) {}
}
