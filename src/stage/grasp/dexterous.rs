//! Dexterous grasps for a multi-fingered hand, from the point cloud and the part mask only — the role
//! DexGraspNet 2.0 plays in the paper.
//!
//! 1. **Grasp centres**: a hand resists little torque, so the grip goes near the observed object's
//!    centroid. On an elongated part (a handle) the centres are where the centroid projects onto the
//!    part's principal axis (PCA of the masked points), kept `end_margin` inside its free ends and
//!    `attached_end_margin` inside an end that meets the rest of the object (a pan's rim), and then
//!    at `center_spacing` steps either side; on a compact part, seeded part points, the half of twice
//!    as many nearest the centroid. Each becomes the middle of the bounding box of the part points in
//!    a slab across the principal axis (a compact part's: all its points within 60 mm, so a knob is
//!    closed on across its middle wherever the point was sampled), moved along the approach to half
//!    the part's width beyond its nearest visible surface: one view sees mostly a bar's top, and a
//!    slab can catch an arch's legs. A compact part's grip then moves `body_shift` along the line the
//!    fingers lie on, away from the rest of the object when that lies to one side (a loop handle's
//!    body). A grip whose fingertips would enter the table starts as much higher.
//! 2. **Palm poses**: the approach runs straight down or against the estimated surface normal; the
//!    opposition axis (thumb → fingers) across the part's principal axis, the thumb on either side,
//!    and twisted about the approach (`twists`) so the arm can reach the hand from other directions.
//! 3. **The pre-shape** comes from the part's size and shape: `wrap` (all fingers and the thumb) for a
//!    bar within the hand's span, `tripod` (thumb against index and middle) for every part, `hook` for
//!    a level bar, `pinch` for thin or small parts; the first `preshapes` that apply are tried.
//! 4. **Refinement** starts at the closure whose pad aperture is the part's observed width and
//!    minimizes an energy in the spirit of DexGraspNet (Wang et al., ICRA 2023): contact distance of
//!    each closing finger's pad to the part's points, a force-closure term (the part's surface
//!    normals where the pads touch should cancel), the pads' misalignment with those surfaces,
//!    hand–cloud penetration (all observed points, not only the part's) and table penetration. The
//!    contact terms see the part completed by mirroring its visible side (Bohg et al. 2011): one view
//!    shows only a part's top and near side, and a pad closing on the hidden side would otherwise
//!    be pulled onto the visible top.
//!    The variables are each closing finger's closure along its pre-shape, kept in [0, 1] so the joints
//!    stay within the pre-shape's range (validated against the URDF limits), and a small palm offset and
//!    twist; a seeded coordinate search minimizes it (no gradients: the hand model is parry shapes). Inside the search only the palm and fingers are checked against the cloud.
//! 5. Candidates whose whole hand (closed, and open at the grasp and at four points back along the
//!    approach) penetrates the observed cloud (the open hand by less than the closed) or
//!    comes near the table, or whose thumb or fingers stay far from the part, are rejected; the rest
//!    are ranked by energy plus a lever-arm penalty and a penalty on a steep grip axis (a pad pressing
//!    down carries none of the weight), those whose palm or fingers come within `off_part_clearance`
//!    of a point off the part after all the others, and returned with the wrist (TCP) pose, the approach,
//!    the open (pregrasp) configuration, the refined contact configuration and the closing target.
//! 6. **Fallback pass** (`GraspGenerator::generate_fallback`): when the episode can plan none of the
//!    candidates (every one out of the arm's reach or with the arm through the table), the same centres
//!    are tried with the twists `fallback_twists` (±1.0, ±1.4 rad) that the first pass left out. A
//!    pinch's grip axis runs along the forearm, so the twist decides where the wrist goes.
//!
//! Our own code: no crate generates dexterous grasps (DexGraspNet is Python and learned).

use nalgebra::{Matrix3, Point3, SymmetricEigen, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{estimate_normals, GraspCandidate, GraspGenerator, GraspRequest, HandGrasp, VoxelGrid};
use crate::base::error::{Error, Result};
use crate::base::math::{rotation_from_zy, to_pose, Iso};
use crate::model::robot::{DexterousHand, JointKind, Preshape, Robot, RobotModel};

mod generate;

/// Settings of the dexterous generator (`[settings.dexterous]`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DexterousSettings {
    /// Part points sampled as grasp centres.
    pub centers: usize,
    /// Approach directions tried per centre and pre-shape.
    pub approaches: usize,
    /// Coordinate-search iterations of the refinement per candidate.
    pub iterations: usize,
    /// Normal-estimation radius (m).
    pub normal_radius: f64,
    /// A pad counts as on the part within this distance of a part point (m). 8 mm, not 12: a pad
    /// 12 mm above a handle lying on the table still counted, and the thumb then closed on its top.
    pub contact_tolerance: f64,
    /// Largest tolerated hand–cloud penetration after refinement (m): depth-camera noise puts a few
    /// points a millimetre or two inside any surface that touches the part.
    pub max_penetration: f64,
    /// Largest tolerated penetration of the observed cloud by the open hand, at the grasp pose and
    /// back along the approach (m). Tighter than `max_penetration`, which allows for pads pressing the
    /// part they close on: nothing should touch the part before the fingers close. With 4 mm, the
    /// tripod's thumb post went down 2.2 mm into a lying knife handle's seen top, and the stiff arm
    /// drove it on at 120-170 N as the approach ended; that grip came away empty.
    pub open_max_penetration: f64,
    /// Clearance kept above the table by every hand shape (m). The fingertips reach past the pads, so
    /// this sets how low a grip from above can hold a handle lying on the table: each millimetre
    /// here is a millimetre the pads sit further above the handle's middle. 1 mm, not 4.
    pub table_clearance: f64,
    /// Energy weights.
    pub w_distance: f64,
    pub w_force_closure: f64,
    pub w_penetration: f64,
    /// Weight of each pad's misalignment with the surface it touches: (1 + pad normal · surface
    /// normal) / 2, 0 when the pad faces the surface squarely, 1 when it is square to it.
    pub w_alignment: f64,
    /// Weight of the hand's nearness to points off the part, (margin − distance)² for the nearest
    /// such point within `off_part_margin` of the palm or a finger in the grasp configuration. A grasp
    /// counts only when every link touching the object touches the target part, and a pad closed on a
    /// handle with its tip a millimetre from the body touches the body once the grip settles: on
    /// grasp20 (MuJoCo) the contacts off the part in 14 of 60 episodes of six handled objects were all
    /// distal phalanges (the teapot's thumb tip through the handle's loop onto the body).
    pub w_off_part: f64,
    /// Distance (m) from the hand within which points off the part count against a placement.
    pub off_part_margin: f64,
    /// A candidate whose palm or fingers, in the grasp configuration, come nearer than this (m) to an
    /// observed point off the part ranks after every candidate that keeps the clearance: a grip
    /// planned with a fingertip 1-2 mm from a pan's body touches it once the grip settles, and the
    /// energy's off-part term alone let such grips rank first. They are demoted, not dropped: with a
    /// learned mask the points off the part include the part's own unmasked points, and dropping
    /// them left the native segmenter's hammer and screwdriver without a grip the arm could reach.
    /// This, not `attached_end_margin`, keeps the hand off the rest of the object (decision 0009).
    /// At most `off_part_margin`, the distance within which the hand sees those points; 0: off.
    pub off_part_clearance: f64,
    /// A compact part's grip moves this far (m) along the line the fingers lie on, away from the rest
    /// of the object when that lies to one side of the part (a loop handle's body), as far as the
    /// part reaches (0: off).
    pub body_shift: f64,
    /// Ranking penalty per metre between the grasp centre and the observed object's centroid (the
    /// lever arm gravity turns the part with).
    pub w_torque: f64,
    /// Ranking penalty on the square of the grip axis's vertical component (thumb pad to finger pad):
    /// a pad pressing down on a part carries none of its weight, and lifting rests on friction at the
    /// other pad alone (the kettle's thumb pressed down on its arch at 27.5 N, and the kettle stayed).
    pub w_level: f64,
    /// An elongated part's grasp centres stay this far inside its free ends (m).
    pub end_margin: f64,
    /// ... and this far inside an end that meets the rest of the object (m): observed points off the
    /// part within `attached_distance` of the part's last centimetre there. 50 mm until decision
    /// 0009, to keep the tripod's twisted fingers and curled thumb tip off a frying pan's rim; that
    /// margin left a folded umbrella's centre of mass 115 mm beyond the grip, and the umbrella turned
    /// in 9 of 10 grips that held (`pivoted`). `off_part_clearance` keeps the hand off the rest of
    /// the object now, and an attached end gets the free end's 20 mm.
    pub attached_end_margin: f64,
    /// How near (m) points off the part must come to an end of an elongated part for it to count as
    /// attached there.
    pub attached_distance: f64,
    /// Spacing of an elongated part's grasp centres along its axis (m).
    pub center_spacing: f64,
    /// Candidates returned at most.
    pub max_candidates: usize,
    /// Pre-shapes tried per grasp centre, in the order the part's shape ranks them.
    pub preshapes: usize,
    /// Rotations of the grip about the approach tried per centre (rad).
    pub twists: Vec<f64>,
    /// Approach directions the fallback pass (`GraspGenerator::generate_fallback`, asked for when no
    /// first-pass candidate can be planned) tries; those beyond `approaches` get every twist.
    pub fallback_approaches: usize,
    /// Rotations about the approach the fallback pass tries besides `twists`. A palm-down pinch's grip
    /// axis runs along the forearm, so the twist decides where the wrist goes: across a part lying
    /// tangentially 0.45 m out, an untwisted grip puts the flange inside the UR5e's inner workspace or
    /// beyond its reach.
    pub fallback_twists: Vec<f64>,
    /// Measure the pads' contact distances to the part completed by mirroring its visible side
    /// ([`complete_by_symmetry`]) rather than to the visible points alone.
    pub symmetry_completion: bool,
    /// The force-closure term sums the part's estimated surface normals at the pads' nearest points
    /// (DexGraspNet's), not the pads' own normals.
    pub surface_force_closure: bool,
}

impl DexterousSettings {
    /// What the bounds table cannot say: the clearance check sees points off the part only within
    /// `off_part_margin` of the hand.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        if self.off_part_clearance > self.off_part_margin {
            return Err((
                "dexterous.off_part_clearance",
                format!(
                    "a clearance at most off_part_margin ({} m): the hand sees points off the part \
                     only that far",
                    self.off_part_margin
                ),
            ));
        }
        Ok(())
    }
}

impl Default for DexterousSettings {
    fn default() -> Self {
        DexterousSettings {
            centers: 6,
            approaches: 2,
            iterations: 24,
            normal_radius: 0.012,
            contact_tolerance: 0.008,
            max_penetration: 0.004,
            open_max_penetration: 0.001,
            table_clearance: 0.001,
            w_distance: 1.0 / (0.005 * 0.005),
            w_force_closure: 10.0,
            w_penetration: 1.0 / (0.002 * 0.002),
            w_alignment: 4.0,
            w_off_part: 1.0 / (0.002 * 0.002),
            off_part_margin: 0.005,
            off_part_clearance: 0.003,
            body_shift: 0.01,
            w_torque: 300.0,
            w_level: 20.0,
            end_margin: 0.02,
            attached_end_margin: 0.02,
            attached_distance: 0.01,
            center_spacing: 0.01,
            max_candidates: 16,
            preshapes: 2,
            twists: vec![0.0, 0.6, -0.6],
            fallback_approaches: 2,
            fallback_twists: vec![1.0, -1.0, 1.4, -1.4],
            symmetry_completion: true,
            surface_force_closure: true,
        }
    }
}

/// The hand as parry shapes in the TCP (palm) frame, posed by forward kinematics of the hand's
/// joints. Built from the robot's URDF collision shapes, so there is no second copy of the geometry.
#[derive(Debug, Clone)]
pub struct HandModel {
    model: RobotModel,
    pub hand: DexterousHand,
    /// Full joint vector with the arm at home; hand entries are overwritten per query.
    reference_q: Vec<f64>,
    arm_dofs: Vec<usize>,
    tcp_link: usize,
    tip_from_tcp: Iso,
    /// Links that move with the TCP: the last arm link, the hand, the camera.
    links: Vec<usize>,
}

/// One posed collision shape of the hand.
#[derive(Clone)]
pub struct HandShape {
    pub link: usize,
    pub shape: SharedShape,
    pub tcp_from_shape: Iso,
}

impl HandModel {
    pub fn from_robot(robot: &Robot) -> Result<Self> {
        let hand = robot
            .dexterous()
            .cloned()
            .ok_or_else(|| Error::Kinematics {
                message: format!("{} carries no dexterous hand", robot.name),
            })?;
        let model = robot.model.clone();
        let last_arm_joint = robot
            .arm
            .path
            .iter()
            .rev()
            .find(|&&k| model.joints[k].kind != JointKind::Fixed)
            .copied()
            .ok_or_else(|| Error::Kinematics {
                message: format!("{} has no movable arm joint", robot.name),
            })?;
        let links = (0..model.links.len())
            .filter(|&l| model.path_to(l).contains(&last_arm_joint))
            .collect();
        Ok(HandModel {
            reference_q: robot.home.clone(),
            arm_dofs: robot.arm.dofs.clone(),
            tcp_link: robot.tcp_link,
            tip_from_tcp: robot.tip_from_tcp,
            links,
            hand,
            model,
        })
    }

    /// tcp_from_link for every link of the model at hand configuration `hand` (a full vector; only
    /// the links in [`Self::links`] are meaningful).
    pub fn tcp_from_links(&self, hand: &[f64]) -> Vec<Iso> {
        let mut q = hand.to_vec();
        for &d in &self.arm_dofs {
            q[d] = self.reference_q[d];
        }
        let poses = self.model.link_poses(&q);
        let tcp_from_base = (poses[self.tcp_link] * self.tip_from_tcp).inverse();
        poses.into_iter().map(|p| tcp_from_base * p).collect()
    }

    /// The hand's collision shapes in the TCP frame.
    pub fn shapes(&self, hand: &[f64]) -> Vec<HandShape> {
        self.shapes_at(&self.tcp_from_links(hand), |_| true)
    }

    /// The collision shapes of the links `keep` accepts, for link poses from [`Self::tcp_from_links`].
    fn shapes_at(&self, poses: &[Iso], keep: impl Fn(usize) -> bool) -> Vec<HandShape> {
        self.links
            .iter()
            .filter(|&&l| keep(l))
            .flat_map(|&l| self.model.links[l].collisions.iter().map(move |c| (l, c)))
            .map(|(l, c)| {
                let (shape, tcp_from_shape) = c.posed(&poses[l]);
                HandShape {
                    link: l,
                    shape,
                    tcp_from_shape,
                }
            })
            .collect()
    }

    /// A finger's pad: the point on its last link's capsule surface, 60 % of the way to the tip, on the
    /// side its last joint flexes towards, and the pad's outward normal (TCP frame).
    pub fn pad(&self, finger: usize, poses: &[Iso]) -> (Point3<f64>, Vector3<f64>) {
        let f = &self.hand.fingers[finger];
        let last = *f.joints.last().expect("a finger has joints");
        let j = &self.model.joints[last];
        let link = j.child;
        let pose = poses[link];
        let (radius, center_z, half) = self.model.links[link]
            .collisions
            .first()
            .map(|c| {
                let h = c.half_extents();
                (h.x, c.link_from_shape.translation.z, h.z)
            })
            .unwrap_or((0.0, 0.0, 0.0));
        // The joint's axis in the child frame (the joint frame is the child frame at zero); the pad faces
        // where the tip moves when the joint flexes: axis × z.
        let flex = j.axis.into_inner().cross(&Vector3::z()).normalize();
        let local = Point3::new(0.0, 0.0, center_z + 0.2 * half) + flex * radius;
        (pose * local, pose.rotation * flex)
    }
}

/// A hand configuration along a pre-shape: each closing finger at its own closure in [0, 1].
fn configure(p: &Preshape, hand: &DexterousHand, closure: &[f64]) -> Vec<f64> {
    let mut q = p.open.clone();
    for (i, &f) in p.fingers.iter().enumerate() {
        for &d in &hand.fingers[f].dofs {
            q[d] = p.open[d] + (p.closed[d] - p.open[d]) * closure[i].clamp(0.0, 1.0);
        }
    }
    q
}

pub struct DexterousGenerator {
    pub hand: HandModel,
    pub settings: DexterousSettings,
}

impl DexterousGenerator {
    pub fn new(hand: HandModel, settings: DexterousSettings) -> Self {
        DexterousGenerator { hand, settings }
    }
}

/// What the generator knows about the part, from the masked points only.
struct PartGeometry {
    /// Centroid of the masked points.
    mean: Point3<f64>,
    /// Principal axes, longest first (unit), and the part's extent along each (m).
    axes: [Vector3<f64>; 3],
    extents: [f64; 3],
}

impl PartGeometry {
    /// A handle or bar: much longer than it is wide.
    fn elongated(&self) -> bool {
        self.extents[0] > 2.5 * self.extents[1]
    }
}

fn part_geometry(points: &[Point3<f64>]) -> PartGeometry {
    let n = points.len().max(1) as f64;
    let mean = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p.coords - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / n);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let axes = order.map(|k| eig.eigenvectors.column(k).into_owned().normalize());
    let extents = axes.map(|a| {
        let (lo, hi) = span_along(points, &Point3::origin(), &a);
        (hi - lo).max(0.0)
    });
    PartGeometry {
        mean: Point3::from(mean),
        axes,
        extents,
    }
}

/// The smallest and largest coordinate of `points` along `dir`, measured from `origin`.
fn span_along<'p>(
    points: impl IntoIterator<Item = &'p Point3<f64>>,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
) -> (f64, f64) {
    points
        .into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let t = (p - origin).dot(dir);
            (lo.min(t), hi.max(t))
        })
}

/// How far (m) a compact part's grip looks around it: its points within this of the sampled point are
/// the part's cross-section, and the points off the part within this of its middle tell where the
/// rest of the object lies.
const COMPACT_REACH: f64 = 0.06;

/// The stretch of an elongated part's axis, from `lo` to `hi`, left for grasp centres `lo_margin` and
/// `hi_margin` inside its ends. A part shorter than both margins is held at the same proportion of
/// its length; the stretch is then one point, and rounding must not turn it inside out.
fn centre_span(lo: f64, hi: f64, lo_margin: f64, hi_margin: f64) -> (f64, f64) {
    let shrink = ((hi - lo) / (lo_margin + hi_margin)).min(1.0);
    let first = lo + lo_margin * shrink;
    (first, (hi - hi_margin * shrink).max(first))
}

/// The part's points and their mirror images through the vertical plane across the line of sight at
/// the middle of the part's extent along it (Bohg et al., "Mind the gap — robotic grasping under
/// incomplete observation", ICRA 2011: most household parts are symmetric about such a plane). One
/// view sees a part's top and near side; without the far side, the pad that closes there finds no
/// point near it and the refinement pulls it up onto the visible top (a thumb on a knob's top rim).
/// `mean` is the part points' centroid ([`PartGeometry::mean`]).
fn complete_by_symmetry(
    part: &[Point3<f64>],
    normals: &[Vector3<f64>],
    mean: &Point3<f64>,
    viewpoint: &Point3<f64>,
) -> (Vec<Point3<f64>>, Vec<Vector3<f64>>) {
    let sight = mean - viewpoint;
    let Some(across) = Vector3::new(sight.x, sight.y, 0.0).try_normalize(1e-6) else {
        // Seen from straight above: no side is hidden.
        return (part.to_vec(), normals.to_vec());
    };
    let (lo, hi) = span_along(part, &Point3::origin(), &across);
    let middle = (lo + hi) / 2.0;
    let points = part
        .iter()
        .copied()
        .chain(
            part.iter()
                .map(|p| p - across * (2.0 * (p.coords.dot(&across) - middle))),
        )
        .collect();
    let normals = normals
        .iter()
        .copied()
        .chain(normals.iter().map(|n| n - across * (2.0 * n.dot(&across))))
        .collect();
    (points, normals)
}

/// Which terms an energy evaluation computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Terms {
    /// Penetration of the cloud and the table only (a placement check).
    CollisionOnly,
    /// Also the pads' distance to the part, force closure and alignment (the refinement's energy).
    WithContacts,
}

/// Which hand links an energy evaluation checks against the cloud and the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Links {
    /// The palm and fingers: what the refinement moves.
    Moving,
    /// Every link, forearm, camera and wrist included (the final check).
    Whole,
}

/// The scene as the generator sees it.
struct Observed {
    /// The thinned cloud: the points off the part first (`off_part` of them), then the part's.
    cloud: Vec<Point3<f64>>,
    off_part: usize,
    cloud_grid: VoxelGrid,
    part: Vec<Point3<f64>>,
    /// The part's points with its occluded far side filled in by mirroring (see
    /// [`complete_by_symmetry`]): the pads' contact distances are measured to these.
    contact_part: Vec<Point3<f64>>,
    /// The estimated outward surface normal at each of `contact_part`.
    contact_normals: Vec<Vector3<f64>>,
    contact_grid: VoxelGrid,
    table_height: f64,
}

/// The energy terms of one hand placement.
#[derive(Debug, Clone, Copy, Default)]
struct Energy {
    total: f64,
    /// Deepest observed point inside the hand (m).
    penetration: f64,
    /// Lowest hand point below the table plus clearance (m; > 0 is a violation).
    table: f64,
    /// How far (m) the nearest point off the part lies inside the off-part margin of the palm or a
    /// finger (0 when none does).
    off_part: f64,
    /// Closing fingers whose pad is within the contact tolerance of the part, thumbs counted apart.
    thumbs_on_part: usize,
    fingers_on_part: usize,
}

/// The refinement's variables: closure per closing finger, then palm offset (m) and twist (rad) in
/// the grasp frame.
#[derive(Debug, Clone)]
struct Placement {
    closure: Vec<f64>,
    offset: Vector3<f64>,
    twist: f64,
}

impl DexterousGenerator {
    /// The pre-shape's grasp frame in the TCP frame at closure `s` (all closing fingers alike): origin
    /// midway between the thumb's pad and the mean of the other closing pads, y from the thumb
    /// towards the fingers, z the pre-shape's approach.
    fn tcp_from_grasp(&self, p: &Preshape, s: f64) -> (Iso, f64) {
        let hand = &self.hand.hand;
        let q = configure(p, hand, &vec![s; p.fingers.len()]);
        let poses = self.hand.tcp_from_links(&q);
        let (mut thumb, mut others) = (Vector3::zeros(), Vector3::zeros());
        let (mut nt, mut no) = (0.0f64, 0.0f64);
        for &f in &p.fingers {
            let (pad, _) = self.hand.pad(f, &poses);
            if hand.fingers[f].thumb {
                thumb += pad.coords;
                nt += 1.0;
            } else {
                others += pad.coords;
                no += 1.0;
            }
        }
        let (thumb, others) = (thumb / nt.max(1.0), others / no.max(1.0));
        let origin = (thumb + others) / 2.0;
        let rot = rotation_from_zy(&p.approach, &(others - thumb));
        (Iso::from_parts(origin.into(), rot), (others - thumb).norm())
    }

    /// The pre-shape's grasp frame and pad aperture on a 5 % grid of closures.
    fn aperture_table(&self, p: &Preshape) -> Vec<(f64, Iso, f64)> {
        (0..=20)
            .map(|k| {
                let s = k as f64 / 20.0;
                let (frame, aperture) = self.tcp_from_grasp(p, s);
                (s, frame, aperture)
            })
            .collect()
    }

    /// Pre-shapes worth trying for this part, by its size and shape.
    fn preshapes_for(&self, g: &PartGeometry) -> Vec<usize> {
        let hand = &self.hand.hand;
        let elongated = g.elongated();
        let cross = g.extents[1];
        let bar = elongated && (0.012..=0.045).contains(&cross);
        let mut names = Vec::new();
        // A bar within the hand's span is wrapped first; every part gets the tripod (two fingers
        // against the thumb resist the part turning about the grip axis better than one); a level bar
        // is also hooked, and a thin or small part pinched.
        if bar {
            names.push("wrap");
        }
        names.push("tripod");
        if bar && g.axes[0].z.abs() < 0.5 {
            names.push("hook");
        }
        if cross < 0.03 || g.extents[0] < 0.04 {
            names.push("pinch");
        }
        names
            .into_iter()
            .filter_map(|n| hand.preshapes.iter().position(|p| p.name == n))
            .collect()
    }

    fn energy(
        &self,
        p: &Preshape,
        world_from_tcp: &Iso,
        q: &[f64],
        seen: &Observed,
        terms: Terms,
        links: Links,
    ) -> Energy {
        let whole_hand = links == Links::Whole;
        let s = &self.settings;
        let hand = &self.hand.hand;
        let mut e = Energy {
            table: f64::NEG_INFINITY,
            ..Energy::default()
        };
        let mut pen_sum = 0.0;
        // The refinement moves the fingers and nudges the palm: there only they are checked against
        // the cloud (the forearm, camera and wrist barely move, and their shapes cover the most cells);
        // the whole hand is checked once at the end.
        let poses = self.hand.tcp_from_links(q);
        let moving = |link: usize| link == hand.palm_link || hand.finger_of_link(link).is_some();
        for shape in self.hand.shapes_at(&poses, |l| whole_hand || moving(l)) {
            let world_from_shape = world_from_tcp * shape.tcp_from_shape;
            let pose = to_pose(&world_from_shape);
            let aabb = shape.shape.compute_aabb(&pose);
            e.table = e
                .table
                .max(seen.table_height + s.table_clearance - aabb.mins.z as f64);
            let c = aabb.center();
            let center = Point3::new(c.x as f64, c.y as f64, c.z as f64);
            let radius = aabb.half_extents().length() as f64;
            // Points off the part count from `off_part_margin` away, but only against the shapes
            // the refinement moves (the whole-hand check is for penetration).
            let margin = if whole_hand { 0.0 } else { s.off_part_margin };
            // A point can be inside the shape only inside its bounding box, and within the margin
            // only inside the box grown by it: the box test skips the projection for most of the
            // points the sphere query returns (0.1 mm of slack for the f32 box).
            let (lo, hi) = (aabb.mins, aabb.maxs);
            let near_box = |pt: &Point3<f64>, pad: f64| {
                let pad = pad + 1e-4;
                pt.x >= lo.x as f64 - pad
                    && pt.x <= hi.x as f64 + pad
                    && pt.y >= lo.y as f64 - pad
                    && pt.y <= hi.y as f64 + pad
                    && pt.z >= lo.z as f64 - pad
                    && pt.z <= hi.z as f64 + pad
            };
            seen.cloud_grid
                .for_each_within(&seen.cloud, &center, radius + margin, |i| {
                    let pt = seen.cloud[i];
                    let off_part = i < seen.off_part && margin > 0.0;
                    if !near_box(&pt, if off_part { margin } else { 0.0 }) {
                        return;
                    }
                    let ppt = parry3d::math::Vector::new(pt.x as f32, pt.y as f32, pt.z as f32);
                    let proj = shape.shape.project_point(&pose, ppt, false);
                    let gap = (proj.point - ppt).length() as f64;
                    if proj.is_inside {
                        pen_sum += gap * gap;
                        e.penetration = e.penetration.max(gap);
                    }
                    if off_part {
                        let signed = if proj.is_inside { -gap } else { gap };
                        e.off_part = e.off_part.max(margin - signed);
                    }
                });
        }
        let mut distance = 0.0;
        let mut misalignment = 0.0;
        let mut normals = Vector3::zeros();
        if terms == Terms::WithContacts {
            for &f in &p.fingers {
                let (pad, n) = self.hand.pad(f, &poses);
                let pad = world_from_tcp * pad;
                let mut nearest = 0.03f64;
                let mut nearest_at = None;
                seen.contact_grid
                    .for_each_within(&seen.contact_part, &pad, 0.03, |i| {
                        let d = (seen.contact_part[i] - pad).norm();
                        if d < nearest {
                            nearest = d;
                            nearest_at = Some(i);
                        }
                    });
                distance += nearest * nearest;
                let n = world_from_tcp.rotation * n;
                // Force closure with the part's surface normals where the pads touch it: a pad
                // pressing obliquely on a round knob pushes along the knob's radius, not its own normal.
                normals += match nearest_at {
                    Some(i) if s.surface_force_closure => -seen.contact_normals[i],
                    _ => n,
                };
                // The pad should face the surface it touches: on a knob's top rim the nearest points
                // face up while the pad faces sideways, and the contact slides off the edge.
                misalignment +=
                    nearest_at.map_or(1.0, |i| (1.0 + n.dot(&seen.contact_normals[i])) / 2.0);
                if nearest <= s.contact_tolerance {
                    if hand.fingers[f].thumb {
                        e.thumbs_on_part += 1;
                    } else {
                        e.fingers_on_part += 1;
                    }
                }
            }
        }
        e.total = s.w_distance * distance
            + s.w_alignment * misalignment
            + s.w_force_closure * normals.norm_squared() / p.fingers.len().max(1) as f64
            + s.w_penetration * pen_sum
            + s.w_off_part * e.off_part.powi(2)
            + s.w_penetration * e.table.max(0.0).powi(2) * 10.0;
        e
    }

    fn evaluate(
        &self,
        p: &Preshape,
        world_from_grasp: &Iso,
        grasp_from_tcp: &Iso,
        x: &Placement,
        seen: &Observed,
    ) -> (Energy, Iso, Vec<f64>) {
        let world_from_tcp = world_from_grasp
            * Iso::from_parts(
                x.offset.into(),
                UnitQuaternion::from_euler_angles(0.0, 0.0, x.twist),
            )
            * grasp_from_tcp;
        let q = configure(p, &self.hand.hand, &x.closure);
        let e = self.energy(
            p,
            &world_from_tcp,
            &q,
            seen,
            Terms::WithContacts,
            Links::Moving,
        );
        (e, world_from_tcp, q)
    }

    /// Seeded coordinate search from the initial placement.
    fn refine(
        &self,
        p: &Preshape,
        world_from_grasp: &Iso,
        grasp_from_tcp: &Iso,
        start_closure: f64,
        seen: &Observed,
        seed: u64,
    ) -> (Energy, Iso, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut x = Placement {
            closure: vec![start_closure; p.fingers.len()],
            offset: Vector3::zeros(),
            twist: 0.0,
        };
        let mut best = self.evaluate(p, world_from_grasp, grasp_from_tcp, &x, seen);
        // A start buried 2 cm in the cloud is not refined out of it within the offsets searched.
        if best.0.penetration > 0.02 {
            return best;
        }
        let n = x.closure.len();
        let iterations = self.settings.iterations;
        for it in 0..iterations {
            let decay = 1.0 - it as f64 / iterations as f64;
            let mut y = x.clone();
            let k = rng.random_range(0..n + 4);
            let step: f64 = rng.random_range(-1.0..1.0) * decay;
            match k {
                k if k < n => y.closure[k] = (y.closure[k] + 0.3 * step).clamp(0.0, 1.0),
                k if k < n + 3 => y.offset[k - n] += 0.01 * step,
                _ => y.twist += 0.3 * step,
            }
            let candidate = self.evaluate(p, world_from_grasp, grasp_from_tcp, &y, seen);
            if candidate.0.total < best.0.total {
                best = candidate;
                x = y;
            }
        }
        best
    }
}

/// Which of the generator's passes builds the hand poses: the first, or the fallback that tries the
/// approaches and twists the first did not.
#[derive(Debug, Clone, Copy)]
enum Pass {
    First,
    Fallback,
}

impl GraspGenerator for DexterousGenerator {
    fn name(&self) -> &str {
        "dexterous"
    }

    fn generate(&self, request: &GraspRequest) -> crate::base::error::Result<Vec<GraspCandidate>> {
        Ok(self.generate_pass(request, Pass::First))
    }

    fn generate_fallback(
        &self,
        request: &GraspRequest,
    ) -> crate::base::error::Result<Vec<GraspCandidate>> {
        Ok(self.generate_pass(request, Pass::Fallback))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a camera 0.5 m to the -x side and above sees of a 32 mm knob (16 mm radius, 10–30 mm
    /// high, centred at x = 0.5): its top and the half of its side that faces the camera.
    fn visible_knob() -> (Vec<Point3<f64>>, Vec<Vector3<f64>>, Point3<f64>) {
        let (centre, radius) = (Point3::new(0.5, 0.0, 0.0), 0.016);
        let (mut points, mut normals) = (Vec::new(), Vec::new());
        for k in 0..72 {
            let a = std::f64::consts::TAU * k as f64 / 72.0;
            let radial = Vector3::new(a.cos(), a.sin(), 0.0);
            for r in [0.004, 0.008, 0.012, 0.016] {
                points.push(centre + radial * r + Vector3::z() * 0.03);
                normals.push(Vector3::z());
            }
            if radial.x < 0.0 {
                for z in [0.01, 0.015, 0.02, 0.025] {
                    points.push(centre + radial * radius + Vector3::z() * z);
                    normals.push(radial);
                }
            }
        }
        (points, normals, Point3::new(0.0, 0.0, 0.5))
    }

    #[test]
    fn symmetry_completion_fills_in_the_far_side_of_a_knob() {
        let (points, normals, viewpoint) = visible_knob();
        let far_side =
            |pts: &[Point3<f64>]| pts.iter().filter(|p| p.x > 0.51 && p.z < 0.029).count();
        assert_eq!(
            far_side(&points),
            0,
            "the test's view already sees the far side"
        );
        let mean = part_geometry(&points).mean;
        let (completed, completed_normals) =
            complete_by_symmetry(&points, &normals, &mean, &viewpoint);
        assert_eq!(completed.len(), 2 * points.len());
        assert!(
            far_side(&completed) >= 20,
            "{} far-side points",
            far_side(&completed)
        );
        for (p, n) in completed.iter().zip(&completed_normals) {
            let radial = Vector3::new(p.x - 0.5, p.y, 0.0);
            if p.z < 0.029 {
                // A side point: on the knob's surface, its normal pointing out of it.
                assert!(
                    (radial.norm() - 0.016).abs() < 1e-9,
                    "{p:?} is off the knob's side"
                );
                assert!(
                    n.dot(&radial.normalize()) > 0.999,
                    "{p:?}: normal {n:?} not outward"
                );
            } else {
                assert!(radial.norm() <= 0.016 + 1e-9 && (n.z - 1.0).abs() < 1e-9);
            }
        }
    }

    /// Regression: grasp20's run panicked in `f64::clamp` ("min > max": 0.004124549136007356 against
    /// 0.004124549136007349) on a handle shorter than its two end margins, where the stretch for grasp
    /// centres is a single point computed from either end.
    #[test]
    fn a_handle_shorter_than_its_end_margins_leaves_a_stretch_not_inside_out() {
        let mut inside_out_before = 0;
        for k in 0..2000 {
            let lo = -0.05 + k as f64 * 1.37e-5;
            let hi = lo + 0.01 + (k % 97) as f64 * 3.1e-4;
            for (a, b) in [(0.05, 0.02), (0.02, 0.05), (0.05, 0.05), (0.03, 0.07)] {
                let (first, last) = centre_span(lo, hi, a, b);
                assert!(first <= last, "{lo} {hi} {a} {b}: {first} > {last}");
                assert!(first >= lo - 1e-12 && last <= hi + 1e-12);
                // The unguarded ends, as computed before the fix.
                let shrink = ((hi - lo) / (a + b)).min(1.0);
                inside_out_before += usize::from(lo + a * shrink > hi - b * shrink);
            }
        }
        // The cases exercise the rounding that panicked (710 of the 8000 come out inside out).
        assert!(inside_out_before > 0);
        // A long part keeps the margins themselves.
        let (first, last) = centre_span(0.0, 0.2, 0.05, 0.02);
        assert!((first - 0.05).abs() < 1e-12 && (last - 0.18).abs() < 1e-12);
    }

    #[test]
    fn symmetry_completion_of_a_part_seen_from_straight_above_adds_nothing() {
        let (points, normals, _) = visible_knob();
        let mean = part_geometry(&points).mean;
        let above = Point3::new(mean.x, mean.y, 0.6);
        let (completed, _) = complete_by_symmetry(&points, &normals, &mean, &above);
        assert_eq!(completed, points);
    }
}
