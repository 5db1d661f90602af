use partgrasp::physics::validate::{box_object, Bench};
use partgrasp::physics::{EngineKind, PhysicsSettings};
use partgrasp::robot::Robot;
use partgrasp::scene::Layout;
use parry3d::shape::SharedShape;
use std::path::Path;
fn main() {
    let robot = Robot::load(Path::new("robots/franka_panda")).unwrap();
    let layout = Layout::load(Path::new("scenes/tabletop.toml")).unwrap();
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let settings = PhysicsSettings::default();
    let b = Bench { engine: EngineKind::Rapier, settings, robot: &robot, layout: &layout };
    let mut o = box_object("c", nalgebra::Vector3::new(0.01,0.01,0.01), args[1], 0.6);
    o.parts[0].shapes[0].1 = SharedShape::capsule_x(0.1, args[2] as f32);
    let t = b.grip(o, 2.0*args[2], args[0], 1.0).unwrap();
    println!("{t:?}");
}
