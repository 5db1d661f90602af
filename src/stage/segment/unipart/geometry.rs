//! The point-set operations around the network, in plain Rust: input normalization, farthest point
//! sampling, k-nearest-neighbour groups and the inverse-distance weights of feature propagation.
//!
//! They produce indices, not gradients, so they run outside the tensor graph; written here because no
//! maintained Rust crate offers FPS or PointNet++'s three-nearest interpolation, and a kd-tree buys
//! nothing at these sizes (256 seeds × ≤ 4096 points is one million distances, ~1 ms). Every choice
//! breaks ties by index, so the same cloud gives the same indices on any machine and thread count.

use std::cmp::Ordering;

pub type P3 = [f32; 3];

fn dist2(a: &P3, b: &P3) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// `(distance², index)` in total order: ties go to the lower index.
fn by_distance(a: &(f32, usize), b: &(f32, usize)) -> Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

/// The similarity transform that puts a cloud in the network's frame: centroid at the origin, the
/// farthest point at radius 1. `normalized = (p - center) / scale`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalization {
    pub center: P3,
    pub scale: f32,
}

impl Normalization {
    /// Centroid and radius of `points`; an empty or single-point cloud gets scale 1.
    pub fn of(points: &[P3]) -> Self {
        let n = points.len().max(1) as f64;
        let mut c = [0.0f64; 3];
        for p in points {
            for k in 0..3 {
                c[k] += p[k] as f64;
            }
        }
        let center = [(c[0] / n) as f32, (c[1] / n) as f32, (c[2] / n) as f32];
        let r = points
            .iter()
            .map(|p| dist2(p, &center))
            .fold(0.0f32, f32::max)
            .sqrt();
        Normalization {
            center,
            scale: if r > 1e-9 { r } else { 1.0 },
        }
    }

    pub fn apply(&self, points: &[P3]) -> Vec<P3> {
        points
            .iter()
            .map(|p| {
                [
                    (p[0] - self.center[0]) / self.scale,
                    (p[1] - self.center[1]) / self.scale,
                    (p[2] - self.center[2]) / self.scale,
                ]
            })
            .collect()
    }
}

/// Farthest point sampling: `n` indices (fewer if the cloud is smaller), starting from the point
/// farthest from the centroid, each next one the point farthest from those chosen so far.
pub fn farthest_point_sampling(points: &[P3], n: usize) -> Vec<usize> {
    let n = n.min(points.len());
    if n == 0 {
        return Vec::new();
    }
    let center = Normalization::of(points).center;
    let first = (0..points.len())
        .map(|i| (dist2(&points[i], &center), i))
        .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)))
        .map_or(0, |(_, i)| i);
    let mut chosen = Vec::with_capacity(n);
    let mut nearest = vec![f32::INFINITY; points.len()];
    let mut last = first;
    chosen.push(first);
    while chosen.len() < n {
        let mut best = (f32::NEG_INFINITY, usize::MAX);
        for (i, p) in points.iter().enumerate() {
            let d = dist2(p, &points[last]);
            if d < nearest[i] {
                nearest[i] = d;
            }
            // Strictly greater keeps the lowest index among equals.
            if nearest[i] > best.0 {
                best = (nearest[i], i);
            }
        }
        last = best.1;
        chosen.push(last);
    }
    chosen
}

/// The `k` nearest points of `points` to `query`, nearest first (fewer if the cloud is smaller).
pub fn k_nearest(points: &[P3], query: &P3, k: usize) -> Vec<usize> {
    let mut d: Vec<(f32, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (dist2(p, query), i))
        .collect();
    let k = k.min(d.len());
    if k == 0 {
        return Vec::new();
    }
    if k < d.len() {
        d.select_nth_unstable_by(k - 1, by_distance);
        d.truncate(k);
    }
    d.sort_unstable_by(by_distance);
    d.into_iter().map(|(_, i)| i).collect()
}

/// kNN groups around each seed: `seeds.len() × k` indices into `points`, row-major. A cloud with fewer
/// than `k` points repeats its nearest points so every group has `k` members (max-pooling is unchanged
/// by repeats).
pub fn knn_groups(points: &[P3], seeds: &[P3], k: usize) -> Vec<usize> {
    let mut out = Vec::with_capacity(seeds.len() * k);
    for s in seeds {
        let g = k_nearest(points, s, k);
        for j in 0..k {
            out.push(g.get(j % g.len().max(1)).copied().unwrap_or(0));
        }
    }
    out
}

/// PointNet++ feature propagation weights: for each point, its three nearest seeds and weights
/// ∝ 1/(d² + ε), summing to 1. Returns `(indices, weights)`, both `points.len() × 3` row-major; with
/// fewer than three seeds the nearest repeats.
pub fn interpolation_weights(points: &[P3], seeds: &[P3]) -> (Vec<usize>, Vec<f32>) {
    const EPS: f32 = 1e-8;
    let mut idx = Vec::with_capacity(points.len() * 3);
    let mut w = Vec::with_capacity(points.len() * 3);
    for p in points {
        let mut best = [(f32::INFINITY, usize::MAX); 3];
        for (j, s) in seeds.iter().enumerate() {
            let cand = (dist2(p, s), j);
            if by_distance(&cand, &best[2]) == Ordering::Less {
                best[2] = cand;
                if by_distance(&best[2], &best[1]) == Ordering::Less {
                    best.swap(1, 2);
                    if by_distance(&best[1], &best[0]) == Ordering::Less {
                        best.swap(0, 1);
                    }
                }
            }
        }
        for b in 1..3 {
            if best[b].1 == usize::MAX {
                best[b] = best[0];
            }
        }
        let inv: Vec<f32> = best.iter().map(|(d, _)| 1.0 / (d + EPS)).collect();
        let total: f32 = inv.iter().sum();
        for (b, v) in best.iter().zip(inv) {
            idx.push(if b.1 == usize::MAX { 0 } else { b.1 });
            w.push(v / total);
        }
    }
    (idx, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Vec<P3> {
        (0..n * n)
            .map(|i| [(i % n) as f32, (i / n) as f32, 0.0])
            .collect()
    }

    #[test]
    fn normalization_centres_and_scales_to_the_unit_sphere() {
        let pts = vec![[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]];
        let n = Normalization::of(&pts);
        assert_eq!(n.center, [2.0, 1.0, 1.0]);
        assert_eq!(n.scale, 1.0);
        let q = n.apply(&pts);
        assert_eq!(q, vec![[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    }

    #[test]
    fn fps_spreads_seeds_and_first_takes_the_extreme_point() {
        let pts = grid(10);
        let s = farthest_point_sampling(&pts, 4);
        assert_eq!(s.len(), 4);
        // The four corners of the square are the farthest-apart set of four.
        let mut corners: Vec<P3> = s.iter().map(|&i| pts[i]).collect();
        corners.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(
            corners,
            vec![
                [0.0, 0.0, 0.0],
                [0.0, 9.0, 0.0],
                [9.0, 0.0, 0.0],
                [9.0, 9.0, 0.0]
            ]
        );
        // Distinct indices, and asking for more than the cloud gives the whole cloud once.
        let all = farthest_point_sampling(&pts[..5], 9);
        let mut sorted = all.clone();
        sorted.sort();
        assert_eq!(sorted, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn fps_minimum_spacing_beats_a_strided_pick() {
        let pts: Vec<P3> = (0..500)
            .map(|i| {
                let t = i as f32 * 0.37;
                [
                    t.sin() * (1.0 + (i % 7) as f32),
                    t.cos(),
                    (i % 13) as f32 * 0.1,
                ]
            })
            .collect();
        let min_gap = |idx: &[usize]| {
            let mut m = f32::INFINITY;
            for a in 0..idx.len() {
                for b in a + 1..idx.len() {
                    m = m.min(dist2(&pts[idx[a]], &pts[idx[b]]));
                }
            }
            m
        };
        let fps = farthest_point_sampling(&pts, 32);
        let strided: Vec<usize> = (0..32).map(|i| i * 500 / 32).collect();
        assert!(min_gap(&fps) > min_gap(&strided));
    }

    #[test]
    fn knn_returns_nearest_first_with_index_tie_break() {
        let pts = grid(5);
        let g = k_nearest(&pts, &[2.0, 2.0, 0.0], 5);
        assert_eq!(g[0], 12); // the point itself
                              // Its four neighbours at distance 1, in index order.
        assert_eq!(&g[1..], &[7, 11, 13, 17]);
        let groups = knn_groups(&pts[..2], &[[0.0, 0.0, 0.0]], 4);
        assert_eq!(groups, vec![0, 1, 0, 1]);
    }

    #[test]
    fn interpolation_weights_sum_to_one_and_favour_the_nearest_seed() {
        let seeds = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [5.0, 5.0, 5.0],
        ];
        let (idx, w) = interpolation_weights(&[[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]], &seeds);
        assert_eq!(&idx[..3], &[0, 1, 2]);
        assert!((w[0] + w[1] + w[2] - 1.0).abs() < 1e-6);
        assert!(w[0] > w[1] && w[1] > w[2]);
        // On a seed, that seed takes (almost) all the weight: features propagate exactly.
        assert_eq!(idx[3], 0);
        assert!(w[3] > 0.999_999);
        // Fewer than three seeds: the nearest repeats.
        let (idx, w) = interpolation_weights(&[[0.2, 0.0, 0.0]], &seeds[..1]);
        assert_eq!(idx, vec![0, 0, 0]);
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }
}
