use facegear_core::model::FaceGear;
use facegear_core::{ForcedSystem, Params};
fn main() {
    let p = Params::default();
    for w in [0.5, 1.03, 1.22, 2.5] {
        let s = FaceGear::new(&p, w).unwrap();
        println!("w {w} rate {:?} T {}", ForcedSystem::fastest_rate(&s), s.period());
    }
    println!("b {}", p.b);
}
