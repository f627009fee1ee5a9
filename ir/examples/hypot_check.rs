//! Compares mathlib::norm with CPython's math.hypot on lines of "a b [c] result" (hex floats).
fn parse(s: &str) -> f64 {
    // python float.hex(): [-]0x1.<hex>p<exp>
    let neg = s.starts_with('-');
    let s = s.trim_start_matches('-').trim_start_matches("0x");
    let (mant, exp) = s.split_once('p').unwrap();
    let (int, frac) = mant.split_once('.').unwrap_or((mant, ""));
    let mut v = u64::from_str_radix(int, 16).unwrap() as f64;
    let mut scale = 1.0 / 16.0;
    for c in frac.chars() {
        v += c.to_digit(16).unwrap() as f64 * scale;
        scale /= 16.0;
    }
    let v = v * 2f64.powi(exp.parse().unwrap());
    if neg {
        -v
    } else {
        v
    }
}
fn main() {
    let text = std::fs::read_to_string(std::env::args().nth(1).unwrap()).unwrap();
    let (mut n, mut bad) = (0, 0);
    for line in text.lines() {
        let v: Vec<f64> = line.split(' ').map(parse).collect();
        let (args, want) = v.split_at(v.len() - 1);
        n += 1;
        if stpr_ir::mathlib::norm(args).to_bits() != want[0].to_bits() {
            bad += 1;
        }
    }
    println!("{bad} of {n} differ");
}
