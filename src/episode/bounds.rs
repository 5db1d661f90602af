//! The range of every number of [`super::EpisodeSettings`] (`base::bounds`), as a scenario's
//! `[settings.*]` tables write them; [`super::EpisodeSettings::check`] holds settings built in code to
//! the same table.
//!
//! How the ranges were chosen: physical limits where there are some (an angle of incidence is at most
//! 90°, a fraction is in [0, 1]); otherwise a generous multiple of the shipped value, wide enough that
//! no sensible study is refused and tight enough that nothing hangs or exhausts memory — the upper ends
//! of time steps, durations, iteration counts and sample counts are what keep an episode finite
//! (`dt = 0`, `hold = 1e9` and `solver_iterations = 1e8` hung before). The settings' own `validate()`
//! still checks cross-field conditions (p1 < p2).

use crate::base::bounds::{rule, Bound, Rule};
use crate::stage::segment::corrupt::MAX_DISTANCE;

use Bound::{AboveTo, Closed, Int};

const PI: f64 = std::f64::consts::PI;
/// Weights of the dexterous generator's cost: the shipped ones go up to 2.5·10⁵.
const MAX_WEIGHT: f64 = 1e9;

/// `[settings.*]` of a scenario, paths below `settings`.
pub const SETTINGS_RULES: &[Rule] = &[
    // physics
    rule("physics.dt", Closed(1e-5, 0.01), "a time step (s)"),
    rule(
        "physics.contact_natural_frequency",
        AboveTo(0.0, 1e4),
        "a frequency (Hz)",
    ),
    rule(
        "physics.contact_damping_ratio",
        AboveTo(0.0, 100.0),
        "a damping ratio",
    ),
    rule(
        "physics.fixed_contact_natural_frequency",
        AboveTo(0.0, 1e4),
        "a frequency (Hz)",
    ),
    rule(
        "physics.fixed_contact_damping_ratio",
        AboveTo(0.0, 100.0),
        "a damping ratio",
    ),
    rule(
        "physics.solver_iterations",
        Int(1, 1000),
        "solver iterations per step",
    ),
    rule(
        "physics.gravity",
        Closed(0.0, 100.0),
        "gravity's magnitude (m/s²)",
    ),
    rule(
        "physics.robot_friction",
        Closed(0.0, 10.0),
        "a friction coefficient",
    ),
    rule(
        "physics.robot_contact_skin",
        Closed(0.0, 0.01),
        "a contact skin (m)",
    ),
    rule(
        "physics.mujoco.contact_timeconst",
        AboveTo(0.0, 1.0),
        "a time constant (s)",
    ),
    rule(
        "physics.mujoco.contact_dampratio",
        AboveTo(0.0, 100.0),
        "a damping ratio",
    ),
    rule(
        "physics.mujoco.solimp[]",
        Closed(0.0, 10.0),
        "a solimp term (MuJoCo's ranges)",
    ),
    rule(
        "physics.mujoco.impratio",
        AboveTo(0.0, 1000.0),
        "a friction-to-normal impedance ratio",
    ),
    rule(
        "physics.mujoco.torsional_friction",
        Closed(0.0, 1.0),
        "a torsional friction (m)",
    ),
    rule(
        "physics.mujoco.iterations",
        Int(1, 10_000),
        "solver iterations per step",
    ),
    // sensor
    rule(
        "sensor.analytic.subpixel_sigma",
        Closed(0.0, 10.0),
        "a disparity noise (px)",
    ),
    rule(
        "sensor.analytic.shift_sigma",
        Closed(0.0, 10.0),
        "a disparity noise (px)",
    ),
    rule(
        "sensor.analytic.subpixel_step",
        AboveTo(0.0, 1.0),
        "a disparity step (px)",
    ),
    rule(
        "sensor.analytic.shadow_noise_factor",
        Closed(0.0, 100.0),
        "a noise factor",
    ),
    rule(
        "sensor.analytic.max_incidence_deg",
        AboveTo(0.0, 90.0),
        "an angle (°)",
    ),
    rule(
        "sensor.analytic.edge_width",
        Int(0, 16),
        "an edge width (px)",
    ),
    rule(
        "sensor.analytic.edge_jump_px",
        AboveTo(0.0, 1000.0),
        "a disparity step (px)",
    ),
    rule(
        "sensor.active_stereo.projector_power",
        Closed(0.0, 1e4),
        "a relative power",
    ),
    rule(
        "sensor.active_stereo.ambient",
        Closed(0.0, 1e4),
        "a relative irradiance",
    ),
    rule(
        "sensor.active_stereo.exposure_target",
        AboveTo(0.0, 1.0),
        "a fraction of full scale",
    ),
    rule(
        "sensor.active_stereo.max_gain",
        AboveTo(0.0, 1000.0),
        "a gain",
    ),
    rule(
        "sensor.active_stereo.dot_density",
        AboveTo(0.0, 1.0),
        "a fraction of cells",
    ),
    rule(
        "sensor.active_stereo.dot_sigma_px",
        AboveTo(0.0, 4.0),
        "a dot radius (px)",
    ),
    rule(
        "sensor.active_stereo.pattern_seed",
        Int(0, i64::MAX),
        "a seed",
    ),
    rule(
        "sensor.active_stereo.speckle_sigma",
        Closed(0.0, 10.0),
        "a relative noise",
    ),
    rule(
        "sensor.active_stereo.thermal_sigma",
        Closed(0.0, 100.0),
        "a noise (grey levels)",
    ),
    rule("sensor.active_stereo.p1", Int(0, 255), "an SGM penalty"),
    rule("sensor.active_stereo.p2", Int(0, 255), "an SGM penalty"),
    rule(
        "sensor.active_stereo.paths",
        Int(4, 8),
        "SGM paths (4 or 8)",
    ),
    rule(
        "sensor.active_stereo.uniqueness",
        Closed(0.0, 10.0),
        "a uniqueness ratio",
    ),
    rule(
        "sensor.active_stereo.lr_max_diff",
        Closed(0.0, 1000.0),
        "a disparity difference (px)",
    ),
    rule(
        "sensor.active_stereo.median",
        Int(1, 3),
        "a median filter size (1 or 3)",
    ),
    rule(
        "sensor.active_stereo.speckle_size",
        Int(0, 1_000_000),
        "a region size (px)",
    ),
    rule(
        "sensor.active_stereo.speckle_range",
        Closed(0.0, 1000.0),
        "a disparity range (px)",
    ),
    // cloud
    rule(
        "cloud.min_height_above_table",
        Closed(-0.1, 0.5),
        "a height (m)",
    ),
    rule("cloud.crop_radius", AboveTo(0.0, 5.0), "a radius (m)"),
    rule("cloud.voxel", Closed(0.0005, 0.1), "a voxel edge (m)"),
    // parallel-jaw grasps
    rule(
        "grasp.friction",
        Closed(0.0, 10.0),
        "a friction coefficient",
    ),
    rule("grasp.samples", Int(1, 100_000), "sampled grasp points"),
    rule("grasp.approach_angles[]", Closed(-PI, PI), "an angle (rad)"),
    rule("grasp.depths[]", Closed(-0.2, 0.2), "a depth (m)"),
    rule("grasp.clearance", Closed(0.0, 0.2), "a clearance (m)"),
    rule(
        "grasp.approach_distance",
        Closed(0.0, 1.0),
        "a distance (m)",
    ),
    rule("grasp.collision_margin", Closed(0.0, 0.1), "a margin (m)"),
    rule(
        "grasp.other_part_clearance",
        Closed(0.0, 0.2),
        "a clearance (m)",
    ),
    rule("grasp.max_hidden_depth", Closed(0.0, 0.2), "a depth (m)"),
    rule("grasp.table_clearance", Closed(0.0, 0.2), "a clearance (m)"),
    rule("grasp.min_points_between", Int(0, 100_000), "a point count"),
    rule("grasp.normal_radius", AboveTo(0.0, 0.2), "a radius (m)"),
    rule("grasp.coverage_weight", Closed(0.0, 1e6), "a weight"),
    rule("grasp.top_k", Int(1, 10_000), "a candidate count"),
    // dexterous grasps
    rule(
        "dexterous.centers",
        Int(1, 10_000),
        "a count of grasp centres",
    ),
    rule(
        "dexterous.approaches",
        Int(1, 1000),
        "a count of approaches",
    ),
    rule(
        "dexterous.iterations",
        Int(0, 100_000),
        "optimizer iterations",
    ),
    rule("dexterous.normal_radius", AboveTo(0.0, 0.2), "a radius (m)"),
    rule(
        "dexterous.contact_tolerance",
        Closed(0.0, 0.2),
        "a distance (m)",
    ),
    rule("dexterous.max_penetration", Closed(0.0, 0.1), "a depth (m)"),
    rule(
        "dexterous.open_max_penetration",
        Closed(0.0, 0.1),
        "a depth (m)",
    ),
    rule(
        "dexterous.table_clearance",
        Closed(0.0, 0.2),
        "a clearance (m)",
    ),
    rule("dexterous.w_*", Closed(0.0, MAX_WEIGHT), "a cost weight"),
    rule(
        "dexterous.off_part_margin",
        Closed(0.0, 0.2),
        "a margin (m)",
    ),
    rule(
        "dexterous.off_part_clearance",
        Closed(0.0, 0.2),
        "a clearance (m)",
    ),
    rule("dexterous.body_shift", Closed(0.0, 0.2), "a distance (m)"),
    rule("dexterous.end_margin", Closed(0.0, 0.5), "a margin (m)"),
    rule(
        "dexterous.attached_end_margin",
        Closed(0.0, 0.5),
        "a margin (m)",
    ),
    rule(
        "dexterous.attached_distance",
        Closed(0.0, 0.2),
        "a distance (m)",
    ),
    rule(
        "dexterous.center_spacing",
        AboveTo(0.0, 0.5),
        "a spacing (m)",
    ),
    rule(
        "dexterous.max_candidates",
        Int(1, 10_000),
        "a candidate count",
    ),
    rule("dexterous.preshapes", Int(1, 100), "a pre-shape count"),
    rule("dexterous.twists[]", Closed(-PI, PI), "an angle (rad)"),
    rule(
        "dexterous.fallback_approaches",
        Int(0, 1000),
        "a count of approaches",
    ),
    rule(
        "dexterous.fallback_twists[]",
        Closed(-PI, PI),
        "an angle (rad)",
    ),
    // scoring
    rule("score.min_rise", AboveTo(0.0, 2.0), "a rise (m)"),
    rule("score.min_clearance", Closed(0.0, 1.0), "a clearance (m)"),
    rule("score.max_hold_slip", AboveTo(0.0, 1.0), "a slip (m)"),
    rule(
        "score.max_approach_push",
        AboveTo(0.0, 1.0),
        "a displacement (m)",
    ),
    // motion
    rule("motion.settle", Closed(0.0, 30.0), "a duration (s)"),
    rule("motion.observe_pause", Closed(0.0, 30.0), "a duration (s)"),
    rule(
        "motion.pregrasp_distance",
        Closed(0.0, 1.0),
        "a distance (m)",
    ),
    rule("motion.close_time", AboveTo(0.0, 30.0), "a duration (s)"),
    rule("motion.close_pause", Closed(0.0, 30.0), "a duration (s)"),
    rule("motion.lift_height", AboveTo(0.0, 1.0), "a height (m)"),
    rule("motion.hold", Closed(0.0, 60.0), "a duration (s)"),
    rule("motion.max_candidates", Int(1, 10_000), "a candidate count"),
    rule(
        "motion.waypoint_spacing",
        Closed(1e-4, 0.5),
        "a spacing (m)",
    ),
    rule(
        "motion.max_branch_change",
        AboveTo(0.0, 2.0 * PI),
        "an angle (rad)",
    ),
    rule("motion.transit_rise", Closed(0.0, 1.0), "a height (m)"),
    rule(
        "motion.observe_rim_band",
        AboveTo(0.0, 0.5),
        "a depth band (m)",
    ),
    rule(
        "motion.observe_rim_pixels",
        Int(1, 10_000_000),
        "a pixel count",
    ),
    rule(
        "motion.observe_edge_pixels",
        Int(1, 10_000_000),
        "a pixel count",
    ),
    rule(
        "motion.observe_backoff",
        AboveTo(0.0, 1.0),
        "a distance (m)",
    ),
    rule("motion.observe_max_backoffs", Int(0, 10), "a count"),
    // invariants
    rule(
        "invariants.max_penetration",
        AboveTo(0.0, 1.0),
        "a depth (m)",
    ),
    rule(
        "invariants.grip_force_ratio[]",
        AboveTo(0.0, 1000.0),
        "a force ratio",
    ),
    rule(
        "invariants.max_tracking_error",
        AboveTo(0.0, 10.0),
        "a distance (m)",
    ),
    rule(
        "invariants.max_hold_relative_speed",
        AboveTo(0.0, 100.0),
        "a speed (m/s)",
    ),
    rule(
        "invariants.max_table_sink",
        AboveTo(0.0, 10.0),
        "a depth (m)",
    ),
    // remote segmenter
    rule(
        "remote_segmenter.timeout_s",
        AboveTo(0.0, 3600.0),
        "a timeout (s)",
    ),
    rule("remote_segmenter.retries", Int(0, 100), "a retry count"),
    rule(
        "remote_segmenter.backoff_s",
        Closed(0.0, 600.0),
        "a back-off (s)",
    ),
    rule(
        "remote_segmenter.threshold",
        Closed(0.0, 1.0),
        "a score threshold",
    ),
    // remote grasp generator
    rule(
        "remote_grasp.timeout_s",
        AboveTo(0.0, 3600.0),
        "a timeout (s)",
    ),
    rule("remote_grasp.retries", Int(0, 100), "a retry count"),
    rule(
        "remote_grasp.backoff_s",
        Closed(0.0, 600.0),
        "a back-off (s)",
    ),
    // oracle-mask corruption sweep (`stage::segment::corrupt`)
    rule("corruption.seed", Int(0, i64::MAX), "a seed"),
    rule(
        "corruption.erode[]",
        Closed(0.0, MAX_DISTANCE),
        "a distance (m)",
    ),
    rule(
        "corruption.dilate[]",
        Closed(0.0, MAX_DISTANCE),
        "a distance (m)",
    ),
    rule(
        "corruption.bleed[]",
        Closed(0.0, MAX_DISTANCE),
        "a distance (m)",
    ),
    rule(
        "corruption.shift[]",
        Closed(0.0, MAX_DISTANCE),
        "a distance (m)",
    ),
    rule(
        "corruption.dropout[]",
        Closed(0.0, 1.0),
        "a fraction of the mask",
    ),
    rule(
        "corruption.truncate[]",
        Closed(0.0, 1.0),
        "a fraction of the mask",
    ),
    rule("corruption.swap[]", Closed(0.0, 1.0), "a probability"),
];
