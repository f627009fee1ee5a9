//! IR codec round trips, validation of hostile input, and the reference evaluator.

use stpr_ir::*;
use stpr_testkit::rng::Rng;

fn sample() -> Module {
    // forbidden iff sqrt(x^2 + y^2) < 1, raise when z < -100, slot 3 = d.
    let d = Expr::Un(
        UnOp::FSqrt,
        Box::new(Expr::Bin(
            BinOp::FAdd,
            Box::new(Expr::Bin(
                BinOp::FMul,
                Box::new(Expr::Local(0)),
                Box::new(Expr::Local(0)),
            )),
            Box::new(Expr::Bin(
                BinOp::FMul,
                Box::new(Expr::Local(1)),
                Box::new(Expr::Local(1)),
            )),
        )),
    );
    let body = vec![
        Stmt::Set(3, d),
        Stmt::If(
            Expr::Bin(
                BinOp::FLt,
                Box::new(Expr::Local(2)),
                Box::new(Expr::F(-100.0)),
            ),
            vec![Stmt::Return(Ret::Raise(ErrKind::Explicit))],
            vec![],
        ),
        Stmt::Block(vec![
            Stmt::Set(4, Expr::I(-7)),
            Stmt::Exit(0),
            Stmt::Return(Ret::NotBool),
        ]),
        Stmt::Return(Ret::Value(vec![Expr::Bin(
            BinOp::FLt,
            Box::new(Expr::Local(3)),
            Box::new(Expr::F(1.0)),
        )])),
    ];
    let bbox = Func {
        params: 0,
        locals: vec![],
        body: vec![Stmt::Return(Ret::Value(vec![
            Expr::F(-1.0),
            Expr::F(1.0),
            Expr::F(-1.0),
            Expr::Call(Fun::Exp, vec![Expr::F(0.0)]),
            Expr::Un(UnOp::IToF, Box::new(Expr::I(0))),
            Expr::F(f64::INFINITY),
        ]))],
    };
    Module {
        object: "disc".into(),
        predicate: Func {
            params: 3,
            locals: vec![Ty::F64, Ty::F64, Ty::F64, Ty::F64, Ty::I64],
            body,
        },
        bbox: Some(bbox),
    }
}

#[test]
fn round_trip() {
    let m = sample();
    validate(&m, &Limits::default()).unwrap();
    let bytes = encode(&m);
    let back = decode(&bytes).unwrap();
    assert_eq!(back, m);
    assert_eq!(encode(&back), bytes);
}

#[test]
fn evaluates() {
    let m = sample();
    assert_eq!(eval_predicate(&m, 0.5, 0.0, 0.0), EvalVerdict::Forbidden);
    assert_eq!(eval_predicate(&m, 2.0, 0.0, 0.0), EvalVerdict::Allowed);
    assert_eq!(eval_predicate(&m, f64::NAN, 0.0, 0.0), EvalVerdict::Allowed);
    assert_eq!(
        eval_predicate(&m, 0.0, 0.0, -200.0),
        EvalVerdict::Raised(ErrKind::Explicit)
    );
    assert_eq!(eval_bbox(&m).unwrap().unwrap()[3], 1.0);
}

fn invalid(m: &Module) -> String {
    validate(m, &Limits::default()).unwrap_err().to_string()
}

#[test]
fn rejects_malformed() {
    let mut m = sample();
    m.predicate.body.push(Stmt::Set(9, Expr::F(0.0)));
    assert!(
        invalid(&m).contains("slot 9 out of range"),
        "{}",
        invalid(&m)
    );

    let mut m = sample();
    m.predicate.body.insert(0, Stmt::Set(3, Expr::I(1)));
    assert!(invalid(&m).contains("expected F64, found I64"));

    let mut m = sample();
    m.predicate.body.insert(0, Stmt::Set(0, Expr::F(1.0)));
    assert!(invalid(&m).contains("parameter"));

    let mut m = sample();
    m.predicate.body.insert(0, Stmt::Exit(0));
    assert!(invalid(&m).contains("exit 0 with only 0"));

    let mut m = sample();
    m.predicate
        .body
        .push(Stmt::Return(Ret::Value(vec![Expr::F(1.0)])));
    assert!(invalid(&m).contains("expected Bool"));

    let mut m = sample();
    m.predicate.params = 2;
    assert!(invalid(&m).contains("parameters"));

    let mut m = sample();
    m.predicate
        .body
        .push(Stmt::Set(3, Expr::Call(Fun::Atan2, vec![Expr::F(1.0)])));
    assert!(invalid(&m).contains("takes 2 arguments"));

    let mut m = sample();
    let mut e = Expr::F(1.0);
    for _ in 0..100 {
        e = Expr::Un(UnOp::FNeg, Box::new(e));
    }
    m.predicate.body.push(Stmt::Set(3, e));
    assert!(invalid(&m).contains("nested deeper"));
}

#[test]
fn rejects_bad_bytes() {
    let bytes = encode(&sample());
    assert!(decode(&bytes[..bytes.len() - 1]).is_err());
    let mut extra = bytes.clone();
    extra.push(0);
    assert!(decode(&extra).unwrap_err().to_string().contains("trailing"));
    assert!(decode(b"STPRIR\x02")
        .unwrap_err()
        .to_string()
        .contains("version"));
    // A length claiming 2^60 items must fail fast, not allocate.
    let mut huge = b"STPRIR\x01".to_vec();
    huge.extend_from_slice(&[0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x10]);
    assert!(decode(&huge).is_err());
    // 10,000 nested negations: a depth error, not a stack overflow.
    let mut deep = bytes[..7].to_vec();
    deep.extend_from_slice(&[0, 3, 4, 0, 0, 0, 1, 0, 0]);
    deep.extend(std::iter::repeat_n([5u8, 0], 10_000).flatten());
    assert!(decode(&deep).is_err());
}

#[test]
fn fuzz_never_panics() {
    let good = encode(&sample());
    let mut rng = Rng(0x9e3779b97f4a7c15);
    for round in 0..200_000 {
        let bytes: Vec<u8> = if round % 2 == 0 {
            // Mutations of a valid module reach deep into the decoder.
            let mut b = good.clone();
            for _ in 0..1 + rng.next_u64() % 4 {
                let i = (rng.next_u64() as usize) % b.len();
                b[i] = rng.next_u64() as u8;
            }
            b
        } else {
            let mut b = b"STPRIR\x01".to_vec();
            let n = rng.next_u64() % 64;
            b.extend((0..n).map(|_| rng.next_u64() as u8));
            b
        };
        if let Ok(m) = decode(&bytes) {
            if validate(&m, &Limits::default()).is_ok() {
                // Valid but random: evaluating must not panic either.
                let _ = eval_predicate(&m, 1.0, -2.0, 0.5);
                let _ = eval_bbox(&m);
            }
        }
    }
}

#[test]
fn python_float_mod_and_floordiv() {
    use stpr_ir::mathlib::*;
    assert_eq!(py_mod(-7.0, 2.0), 1.0);
    assert_eq!(py_mod(7.0, -2.0), -1.0);
    assert!(py_mod(-0.0, 2.0).to_bits() == 0.0f64.to_bits());
    assert!(py_mod(0.0, -2.0).is_sign_negative());
    assert_eq!(py_floordiv(-7.0, 2.0), -4.0);
    assert_eq!(py_floordiv(7.5, -2.0), -4.0);
    assert_eq!(i_floordiv(-7, 2), -4);
    // Guarded by IDivOv in lowered code; evaluated anyway on the side a select drops.
    assert_eq!(i_floordiv(i64::MIN, -1), i64::MIN);
    assert_eq!(i_mod(-7, 2), 1);
    assert_eq!(i_mod(7, -2), -1);
    assert_eq!(i_cmp_f(3, 3.5), -1);
    assert_eq!(i_cmp_f(i64::MAX, i64::MAX as f64), -1);
    assert_eq!(i_cmp_f(-3, -3.0), 0);
    assert_eq!(i_cmp_f(0, f64::NAN), 2);
    assert_eq!(norm(&[3.0, 4.0]), 5.0);
    assert_eq!(norm(&[f64::NAN, f64::INFINITY]), f64::INFINITY);
}
