fn main() {
    let f = std::env::args().nth(1).unwrap();
    let pat = std::env::args().nth(2).unwrap();
    let sb = stpr_runtime::Sandbox::new().unwrap();
    sb.warm_up().unwrap();
    let src = std::fs::read_to_string(&f).unwrap();
    assert!(src.contains(&pat));
    let mut v = Vec::new();
    for i in 0..150 {
        let s = src.replacen(&pat, &format!("{:?}", pat.parse::<f64>().unwrap() + i as f64 * 1e-9), 1);
        let p = sb.load(&s, None).unwrap();
        v.push(p.compile_time().unwrap().as_secs_f64() * 1e3);
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!("lower+compile median {:.2} ms, min {:.2}, max {:.2}", v[v.len() / 2], v[0], v[v.len() - 1]);
}
