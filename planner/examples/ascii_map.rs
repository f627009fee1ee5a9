//! Prints a world's free space at the robot's height as ASCII (for picking test points).
use std::path::PathBuf;
use stpr_planner::{
    geometry::Point,
    validity::ClearanceChecker,
    world::{load_world, ModelPath},
};
fn main() {
    let file = PathBuf::from(std::env::args().nth(1).expect("world file"));
    let r: f64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.2);
    let w = load_world(&file, &ModelPath::for_file(&file, &[])).unwrap();
    let mut c = ClearanceChecker::new(r, r / 2.0);
    for col in &w.collisions {
        c.add_shape(col.name.clone(), col.shape.clone());
    }
    let b = w.bounds().unwrap();
    let step = 0.25;
    let mut y = b.max.y;
    while y >= b.min.y {
        let mut x = b.min.x;
        let mut line = format!("{y:6.2} ");
        while x <= b.max.x {
            line.push(if c.is_valid(&Point::new(x, y, 0.1)) {
                '.'
            } else {
                '#'
            });
            x += step;
        }
        println!("{line}");
        y -= step;
    }
    println!("x from {} step {step}", b.min.x);
}
