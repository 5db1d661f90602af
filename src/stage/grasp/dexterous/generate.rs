//! One pass of the dexterous generator: grasp centres on the masked part, approaches and twists,
//! pre-shapes by the part's size and shape, the refinement of each, and the ranked candidates.

use super::*;

/// One hand placement to refine.
#[derive(Debug, Clone, Copy)]
struct Job {
    preshape: usize,
    /// Where the grip closes (world).
    center: Point3<f64>,
    approach: Vector3<f64>,
    /// The direction from the thumb to the fingers.
    side: Vector3<f64>,
    /// The part's width across the grip (m).
    width: f64,
}

/// The twists about the approach a pass tries.
struct Twists {
    first: Vec<f64>,
    /// The fallback's twists at the first pass's approaches: those the first did not try.
    extra: Vec<f64>,
    /// Every twist, for the fallback's approaches beyond the first pass's.
    every: Vec<f64>,
}

impl DexterousGenerator {
    pub(super) fn generate_pass(&self, request: &GraspRequest, pass: Pass) -> Vec<GraspCandidate> {
        let s = &self.settings;
        let Some((seen, normals, geometry)) = self.observe(request) else {
            return Vec::new();
        };
        let mut rng = ChaCha8Rng::seed_from_u64(request.seed ^ 0xD3C7_E20A);
        let cloud = &request.cloud.points;
        let n = cloud.len().max(1) as f64;
        let centroid = Point3::from(cloud.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n);
        let centers = self.grasp_centers(&seen, &geometry, &centroid, &mut rng);
        let preshapes: Vec<usize> = self
            .preshapes_for(&geometry)
            .into_iter()
            .take(s.preshapes)
            .collect();
        // The closure ↔ aperture relation of each pre-shape, for every job to look up.
        let apertures: Vec<Vec<(f64, Iso, f64)>> = self
            .hand
            .hand
            .preshapes
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if preshapes.contains(&i) {
                    self.aperture_table(p)
                } else {
                    Vec::new()
                }
            })
            .collect();
        let mut jobs = Vec::new();
        for &c in &centers {
            jobs.extend(self.center_jobs(&seen, &geometry, c, &normals[c], &preshapes, pass));
        }
        let found: Vec<Option<(GraspCandidate, bool)>> = jobs
            .par_iter()
            .enumerate()
            .map(|(k, job)| {
                self.evaluate_job(job, &apertures[job.preshape], &seen, &centroid, request, k)
            })
            .collect();
        let mut out: Vec<(GraspCandidate, bool)> = found.into_iter().flatten().collect();
        // Grips that keep `off_part_clearance` from the points off the part first, by score; those
        // nearer only after them, for when none of the first can be planned: with a learned mask the
        // points "off the part" include the part's own unmasked points.
        out.sort_by(|(a, a_near), (b, b_near)| {
            a_near.cmp(b_near).then(b.score.total_cmp(&a.score))
        });
        out.truncate(s.max_candidates);
        out.into_iter().map(|(c, _)| c).collect()
    }

    /// The scene as the generator sees it, the part's estimated normals and its shape; None when the
    /// mask holds too few points.
    fn observe(
        &self,
        request: &GraspRequest,
    ) -> Option<(Observed, Vec<Vector3<f64>>, PartGeometry)> {
        let s = &self.settings;
        // The masked points, and the rest of the cloud (kept apart for the off-part term).
        let (mut part, mut off_part) = (Vec::new(), Vec::new());
        for (p, &m) in request.cloud.points.iter().zip(&request.mask.mask) {
            if m {
                part.push(*p);
            } else {
                off_part.push(*p);
            }
        }
        if part.len() < 10 {
            return None;
        }
        let part_grid = VoxelGrid::new(&part, s.normal_radius);
        let normals = estimate_normals(&part, &part_grid, s.normal_radius, &request.viewpoint);
        let geometry = part_geometry(&part);
        // Penetration is checked against the cloud thinned to one point per 5 mm voxel: the hand's
        // smallest shape (a 9 mm capsule) still meets every surface, at a fraction of the points.
        // The points off the part and the part's are thinned apart, so each keeps its label.
        let mut thinned = VoxelGrid::thin(&off_part, 0.005);
        let off_part_count = thinned.len();
        thinned.extend(VoxelGrid::thin(&part, 0.005));
        let (contact_part, contact_normals) = if s.symmetry_completion {
            complete_by_symmetry(&part, &normals, &geometry.mean, &request.viewpoint)
        } else {
            (part.clone(), normals.clone())
        };
        let seen = Observed {
            cloud_grid: VoxelGrid::new(&thinned, 0.02),
            cloud: thinned,
            off_part: off_part_count,
            part,
            contact_grid: VoxelGrid::new(&contact_part, s.normal_radius),
            contact_part,
            contact_normals,
            table_height: request.table_height,
        };
        Some((seen, normals, geometry))
    }

    /// The part points the grips centre on.
    ///
    /// The observed object's centroid stands in for its centre of mass: a hand's grip resists little
    /// torque, so among the part's points those nearest the rest of the object are held first (a pan
    /// by the root of its handle, not its end). On a compact part twice the centres are drawn and the
    /// nearer half kept.
    fn grasp_centers(
        &self,
        seen: &Observed,
        geometry: &PartGeometry,
        centroid: &Point3<f64>,
        rng: &mut ChaCha8Rng,
    ) -> Vec<usize> {
        let s = &self.settings;
        if geometry.elongated() {
            return self.centers_along_axis(seen, geometry, centroid);
        }
        let mut drawn: Vec<usize> = (0..2 * s.centers)
            .map(|_| rng.random_range(0..seen.part.len()))
            .collect();
        drawn.sort_by(|&a, &b| {
            (seen.part[a] - centroid)
                .norm()
                .total_cmp(&(seen.part[b] - centroid).norm())
        });
        drawn.into_iter().take(s.centers).collect()
    }

    /// An elongated part (a handle) is held where the centroid projects onto its axis, kept
    /// `end_margin` inside the part's free ends (the fingers are 20 mm wide) and `attached_end_margin`
    /// inside an end that meets the rest of the object, then at steps of `center_spacing` either side:
    /// gravity then turns the part little about the grip.
    fn centers_along_axis(
        &self,
        seen: &Observed,
        geometry: &PartGeometry,
        centroid: &Point3<f64>,
    ) -> Vec<usize> {
        let s = &self.settings;
        let axis = geometry.axes[0];
        let nearest = |target: &Point3<f64>| {
            (0..seen.part.len())
                .min_by(|&a, &b| {
                    (seen.part[a] - target)
                        .norm()
                        .total_cmp(&(seen.part[b] - target).norm())
                })
                .unwrap_or(0)
        };
        let mean = geometry.mean;
        let (lo, hi) = span_along(&seen.part, &mean, &axis);
        // An end is attached when the cloud's points off the part come within `attached_distance` of
        // the part's last centimetre there.
        let attached = |end: f64, inward: f64| {
            seen.part
                .iter()
                .filter(|p| ((*p - mean).dot(&axis) - end) * inward < 0.01)
                .any(|p| {
                    let mut near = false;
                    seen.cloud_grid
                        .for_each_within(&seen.cloud, p, s.attached_distance, |i| {
                            near |= i < seen.off_part;
                        });
                    near
                })
        };
        let margin_at = |end: f64, inward: f64| {
            if attached(end, inward) {
                s.attached_end_margin
            } else {
                s.end_margin
            }
        };
        let (first, last) = centre_span(lo, hi, margin_at(lo, 1.0), margin_at(hi, -1.0));
        let along = (centroid - mean).dot(&axis).clamp(first, last);
        let mut picked: Vec<usize> = Vec::new();
        for k in 0..4 * s.centers {
            // 0, +1, -1, +2, -2, ... steps from the centroid's projection.
            let step = k.div_ceil(2) as f64 * if k % 2 == 1 { 1.0 } else { -1.0 };
            let t = along + step * s.center_spacing;
            if t < first - 1e-9 || t > last + 1e-9 {
                continue;
            }
            let c = nearest(&(mean + axis * t));
            if !picked.contains(&c) {
                picked.push(c);
            }
            if picked.len() == s.centers {
                break;
            }
        }
        picked
    }

    /// The twists of each pass: the fallback tries what the first did not, the extra twists at the
    /// first pass's approaches and every twist at the approaches beyond them.
    fn twists(&self) -> Twists {
        let s = &self.settings;
        let extra: Vec<f64> = s
            .fallback_twists
            .iter()
            .filter(|t| !s.twists.contains(t))
            .copied()
            .collect();
        let every = s.twists.iter().chain(&extra).copied().collect();
        Twists {
            first: s.twists.clone(),
            extra,
            every,
        }
    }

    /// The placements around one grasp centre: each approach the pass tries, each pre-shape, the thumb
    /// on either side, each twist.
    fn center_jobs(
        &self,
        seen: &Observed,
        geometry: &PartGeometry,
        c: usize,
        normal: &Vector3<f64>,
        preshapes: &[usize],
        pass: Pass,
    ) -> Vec<Job> {
        let s = &self.settings;
        let axis = geometry.axes[0];
        let elongated = geometry.elongated();
        // The cross-section of a bar around the sampled point: its centre is where the grasp closes,
        // so pads land on both sides of the bar. A compact part (a knob) is closed on across its
        // middle wherever the point was sampled: a 24 mm slab cut off-centre from a 32 mm knob put the
        // grip 7-11 mm beside its axis, and the fingers pushed the knob sideways past the thumb.
        let p0 = seen.part[c];
        let slab: Vec<&Point3<f64>> = seen
            .part
            .iter()
            .filter(|p| !elongated || ((*p - p0).dot(&axis)).abs() < 0.012)
            .filter(|p| (*p - p0).norm() < COMPACT_REACH)
            .collect();
        // The middle of the slab's bounding box, not its centroid: a single view sees mostly the top
        // of a bar, and the centroid would put the grasp above the bar's axis.
        let (lo, hi) = slab.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
        );
        let center = (lo + hi) / 2.0;
        let body = (!elongated && s.body_shift > 0.0)
            .then(|| body_of(seen, &center))
            .flatten();
        let down = -Vector3::z();
        let approaches = [
            down,
            -normal,
            (down - normal).try_normalize(1e-6).unwrap_or(down),
            (down + axis.cross(&down) * 0.5).normalize(),
        ];
        let tried = match pass {
            Pass::First => s.approaches,
            Pass::Fallback => s.fallback_approaches.max(s.approaches),
        };
        let twists = self.twists();
        let mut jobs = Vec::new();
        for (ai, a) in approaches.iter().enumerate().take(tried) {
            let twists: &[f64] = match pass {
                Pass::First => &twists.first,
                Pass::Fallback if ai < s.approaches => &twists.extra,
                Pass::Fallback => &twists.every,
            };
            // Close across the part's long axis; for a compact part any direction across the approach.
            let across = axis.cross(a);
            let y = if across.norm() > 0.2 {
                across.normalize()
            } else {
                a.cross(&Vector3::x())
                    .try_normalize(1e-6)
                    .unwrap_or(Vector3::y())
            };
            // The part's width across the grip, from the slab's visible points.
            let (lo, hi) = span_along(slab.iter().copied(), &Point3::origin(), &y);
            let width = (hi - lo).max(0.005);
            // The grip closes at the part's middle along the approach: half its width beyond the
            // nearest visible surface. The view sees the near side of a bar, and a slab that also
            // catches an arch's legs or the body under a handle would put the centre too deep.
            let (near, _) = span_along(slab.iter().copied(), &Point3::origin(), a);
            let center = center + a * (near + width / 2.0 - center.dot(a));
            // Thumb on either side: mirror images of one grasp that put the arm on opposite sides, so
            // one of them is usually within reach. Twisted about the approach too: the grip then
            // crosses a bar obliquely, but the arm reaches the hand from other directions.
            for &pi in preshapes {
                for side in [y, -y] {
                    for &twist in twists {
                        let side = UnitQuaternion::from_scaled_axis(*a * twist) * side;
                        let at = self.shifted_off_body(&slab, center, body, &side, a);
                        jobs.push(Job {
                            preshape: pi,
                            center: Point3::from(at),
                            approach: *a,
                            side,
                            width,
                        });
                    }
                }
            }
        }
        jobs
    }

    /// The fingers lie side by side along side × approach: there the hand reaches furthest beyond the
    /// part, and there the grip moves `body_shift` off the body of a compact part (never further than
    /// 10 mm short of the part's end that way).
    fn shifted_off_body(
        &self,
        slab: &[&Point3<f64>],
        center: Vector3<f64>,
        body: Option<Vector3<f64>>,
        side: &Vector3<f64>,
        approach: &Vector3<f64>,
    ) -> Vector3<f64> {
        let (Some(body), Some(along)) = (body, side.cross(approach).try_normalize(1e-6)) else {
            return center;
        };
        let away = (center - body).dot(&along);
        if away.abs() > 0.01 {
            let dir = along * away.signum();
            let (_, reach) = span_along(slab.iter().copied(), &Point3::from(center), &dir);
            center + dir * self.settings.body_shift.min((reach - 0.01).max(0.0))
        } else {
            center
        }
    }

    /// Refines one placement and checks it: the refined hand must not enter the cloud or the table,
    /// must touch the part with the thumb and a finger, and the open hand must fit at the grasp and
    /// along the way in.
    fn evaluate_job(
        &self,
        job: &Job,
        apertures: &[(f64, Iso, f64)],
        seen: &Observed,
        centroid: &Point3<f64>,
        request: &GraspRequest,
        k: usize,
    ) -> Option<(GraspCandidate, bool)> {
        let s = &self.settings;
        let p = &self.hand.hand.preshapes[job.preshape];
        let world_from_grasp = Iso::from_parts(
            job.center.coords.into(),
            rotation_from_zy(&job.approach, &job.side),
        );
        // Start with the pads on the part's sides: the closure whose aperture is the part's width
        // across the grip.
        let (start_closure, tcp_from_grasp) = apertures
            .iter()
            .min_by(|a, b| (a.2 - job.width).abs().total_cmp(&(b.2 - job.width).abs()))
            .map(|&(s, frame, _)| (s, frame))
            .unwrap_or((0.5, Iso::identity()));
        let grasp_from_tcp = tcp_from_grasp.inverse();
        let world_from_grasp =
            self.above_the_table(p, &world_from_grasp, &grasp_from_tcp, start_closure, seen);
        let (e, world_from_tcp, q) = self.refine(
            p,
            &world_from_grasp,
            &grasp_from_tcp,
            start_closure,
            seen,
            request.seed.wrapping_add(k as u64 * 7919),
        );
        if e.penetration > s.max_penetration || e.table > 0.0 {
            return None;
        }
        // `e.off_part` is how far the nearest point off the part lies inside the margin.
        let near_off_part =
            s.off_part_clearance > 0.0 && e.off_part > s.off_part_margin - s.off_part_clearance;
        let whole = self.energy(
            p,
            &world_from_tcp,
            &q,
            seen,
            Terms::CollisionOnly,
            Links::Whole,
        );
        if whole.penetration > s.max_penetration
            || whole.table > 0.0
            || e.thumbs_on_part == 0
            || e.fingers_on_part == 0
        {
            return None;
        }
        let approach = world_from_grasp.rotation * Vector3::z();
        if !self.open_hand_fits(p, &world_from_tcp, &approach, seen) {
            return None;
        }
        let poses = self.hand.tcp_from_links(&q);
        let finger = |thumb: bool| {
            p.fingers
                .iter()
                .copied()
                .find(|&f| self.hand.hand.fingers[f].thumb == thumb)
        };
        let (thumb, other) = (finger(true)?, finger(false)?);
        let contacts = [thumb, other].map(|f| world_from_tcp * self.hand.pad(f, &poses).0);
        let thumb_to_finger = contacts[1] - contacts[0];
        let grip_axis = thumb_to_finger
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::zeros);
        let candidate = GraspCandidate {
            world_from_tcp,
            width: thumb_to_finger.norm(),
            score: -e.total
                - s.w_torque * (world_from_grasp.translation.vector - centroid.coords).norm()
                - s.w_level * grip_axis.z.powi(2),
            contacts,
            hand: Some(HandGrasp {
                preshape: p.name.clone(),
                open: p.open.clone(),
                grasp: q,
                closed: p.closed.clone(),
                approach,
            }),
        };
        Some((candidate, near_off_part))
    }

    /// A grip whose fingertips would dig into the table starts higher on the part: the fingers reach
    /// past the pads, and a part lying on the table is still held above its middle when the sides are
    /// steep (a box handle) or the part is light.
    fn above_the_table(
        &self,
        p: &Preshape,
        world_from_grasp: &Iso,
        grasp_from_tcp: &Iso,
        start_closure: f64,
        seen: &Observed,
    ) -> Iso {
        let start = configure(p, &self.hand.hand, &vec![start_closure; p.fingers.len()]);
        let e = self.energy(
            p,
            &(world_from_grasp * grasp_from_tcp),
            &start,
            seen,
            Terms::CollisionOnly,
            Links::Moving,
        );
        if e.table > 0.0 {
            Iso::from_parts(
                (world_from_grasp.translation.vector + Vector3::z() * (e.table + 0.001)).into(),
                world_from_grasp.rotation,
            )
        } else {
            *world_from_grasp
        }
    }

    /// The hand approaches open: that configuration must fit at the grasp pose, and on the way in (the
    /// open hand swept back along the approach).
    fn open_hand_fits(
        &self,
        p: &Preshape,
        world_from_tcp: &Iso,
        approach: &Vector3<f64>,
        seen: &Observed,
    ) -> bool {
        let s = &self.settings;
        for back in [0.0, 0.02, 0.04, 0.07, 0.1] {
            let at = Iso::from_parts(
                (world_from_tcp.translation.vector - approach * back).into(),
                world_from_tcp.rotation,
            );
            let open = self.energy(p, &at, &p.open, seen, Terms::CollisionOnly, Links::Whole);
            if open.penetration > s.open_max_penetration || open.table > 0.0 {
                return false;
            }
        }
        true
    }
}

/// Where the rest of the object lies from a compact part: the mean of the points off the part within
/// `COMPACT_REACH` of its middle.
fn body_of(seen: &Observed, center: &Vector3<f64>) -> Option<Vector3<f64>> {
    let mut sum = Vector3::zeros();
    let mut count = 0usize;
    let middle = Point3::from(*center);
    seen.cloud_grid
        .for_each_within(&seen.cloud, &middle, COMPACT_REACH, |i| {
            if i < seen.off_part {
                sum += seen.cloud[i].coords;
                count += 1;
            }
        });
    (count > 0).then(|| sum / count as f64)
}
