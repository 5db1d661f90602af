//! Semi-global matching as the D415 computes depth: census transform, path aggregation (horizontal, vertical,
//! diagonal), speckle removal and median filtering.

use super::*;

/// 7×7 census: bit set where the neighbour is brighter than the centre (48 bits; border pixels get 0).
pub(super) fn census(image: &[u8], w: usize, h: usize) -> Vec<u64> {
    let mut out = vec![0u64; w * h];
    let r = CENSUS_RADIUS;
    out.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        if v < r || v + r >= h {
            return;
        }
        for u in r..w.saturating_sub(r) {
            let centre = image[v * w + u];
            let mut code = 0u64;
            for dv in 0..2 * r + 1 {
                let base = (v + dv - r) * w + u - r;
                for du in 0..2 * r + 1 {
                    if dv == r && du == r {
                        continue;
                    }
                    code = (code << 1) | (image[base + du] > centre) as u64;
                }
            }
            row[u] = code;
        }
    });
    out
}

/// One SGM step: `cur[d] = c[d] + min(prev[d], prev[d±1] + p1, min_prev + p2) − min_prev`, returning
/// min(cur) for the next step. Path costs never exceed the largest census cost + p2 (≤ 255, checked in
/// [`StereoSettings::validate`]), so they are `u8`: 32 lanes per AVX2 instruction.
#[inline]
pub(super) fn path_step(c: &[u8], prev: &[u8], min_prev: u8, cur: &mut [u8], p1: u8, p2: u8) -> u8 {
    let nd = c.len();
    let jump = min_prev + p2;
    if nd == 1 {
        cur[0] = c[0] + prev[0].min(jump) - min_prev;
        return cur[0];
    }
    cur[0] = c[0] + prev[0].min(prev[1] + p1).min(jump) - min_prev;
    cur[nd - 1] = c[nd - 1] + prev[nd - 1].min(prev[nd - 2] + p1).min(jump) - min_prev;
    let mut min_cur = cur[0].min(cur[nd - 1]);
    // The middle, written as zipped slices so it vectorizes.
    for ((((o, &cd), &here), &lo), &hi) in cur[1..nd - 1]
        .iter_mut()
        .zip(&c[1..nd - 1])
        .zip(&prev[1..nd - 1])
        .zip(&prev[..nd - 2])
        .zip(&prev[2..])
    {
        *o = cd + here.min(lo.min(hi) + p1).min(jump) - min_prev;
        min_cur = min_cur.min(*o);
    }
    min_cur
}

pub(super) fn start_path(c: &[u8], cur: &mut [u8]) -> u8 {
    cur.copy_from_slice(c);
    c.iter().copied().min().unwrap_or(0)
}

/// Left-to-right and right-to-left paths, in parallel over rows; initializes `sum`.
pub(super) fn aggregate_horizontal(
    cost: &[u8],
    sum: &mut [u16],
    w: usize,
    nd: usize,
    p1: u8,
    p2: u8,
) {
    sum.par_chunks_mut(w * nd)
        .zip(cost.par_chunks(w * nd))
        .for_each_init(
            || (vec![0u8; nd], vec![0u8; nd]),
            |(prev, cur), (srow, crow)| {
                for order in [true, false] {
                    let mut min_prev = 0;
                    for step in 0..w {
                        let u = if order { step } else { w - 1 - step };
                        let c = &crow[u * nd..(u + 1) * nd];
                        min_prev = if step == 0 {
                            start_path(c, cur)
                        } else {
                            path_step(c, prev, min_prev, cur, p1, p2)
                        };
                        let s = &mut srow[u * nd..(u + 1) * nd];
                        if order {
                            // The first path initializes the sums (no separate clearing pass).
                            for (s, &x) in s.iter_mut().zip(cur.iter()) {
                                *s = x as u16;
                            }
                        } else {
                            for (s, &x) in s.iter_mut().zip(cur.iter()) {
                                *s += x as u16;
                            }
                        }
                        std::mem::swap(prev, cur);
                    }
                }
            },
        );
}

/// Top-to-bottom and bottom-to-top paths: the image is cut into vertical strips, and each strip runs
/// both paths over all rows on its own thread (no synchronization per row).
pub(super) fn aggregate_vertical(
    cost: &[u8],
    sum: &mut [u16],
    w: usize,
    h: usize,
    nd: usize,
    p1: u8,
    p2: u8,
) {
    let strips = (rayon::current_num_threads() * 2).clamp(1, w);
    let strip_w = w.div_ceil(strips);
    // strip k's slice of every row of `sum`.
    let mut parts: Vec<Vec<&mut [u16]>> = (0..strips).map(|_| Vec::with_capacity(h)).collect();
    for row in sum.chunks_mut(w * nd) {
        for (k, piece) in row.chunks_mut(strip_w * nd).enumerate() {
            parts[k].push(piece);
        }
    }
    parts.into_par_iter().enumerate().for_each(|(k, mut rows)| {
        let first = k * strip_w;
        let cols = rows.first().map_or(0, |r| r.len() / nd);
        let mut prev = vec![0u8; cols * nd];
        let mut cur = vec![0u8; cols * nd];
        let mut prev_min = vec![0u8; cols];
        for down in [true, false] {
            for step in 0..h {
                let v = if down { step } else { h - 1 - step };
                let crow = &cost[(v * w + first) * nd..(v * w + first + cols) * nd];
                let srow = &mut rows[v];
                for col in 0..cols {
                    let c = &crow[col * nd..(col + 1) * nd];
                    let cu = &mut cur[col * nd..(col + 1) * nd];
                    prev_min[col] = if step == 0 {
                        start_path(c, cu)
                    } else {
                        path_step(
                            c,
                            &prev[col * nd..(col + 1) * nd],
                            prev_min[col],
                            cu,
                            p1,
                            p2,
                        )
                    };
                    for (s, &x) in srow[col * nd..(col + 1) * nd].iter_mut().zip(cu.iter()) {
                        *s += x as u16;
                    }
                }
                std::mem::swap(&mut prev, &mut cur);
            }
        }
    });
}

/// Diagonal paths (`dy` = ±1, `dx` = ±1): rows in order, each row in parallel over chunks of columns.
#[allow(clippy::too_many_arguments)]
pub(super) fn aggregate_diagonal(
    cost: &[u8],
    sum: &mut [u16],
    w: usize,
    h: usize,
    nd: usize,
    dy: isize,
    dx: isize,
    p1: u8,
    p2: u8,
) {
    const CHUNK: usize = 64;
    let mut prev = vec![0u8; w * nd];
    let mut cur = vec![0u8; w * nd];
    let mut prev_min = vec![0u8; w];
    let mut cur_min = vec![0u8; w];
    for step in 0..h {
        let v = if dy > 0 { step } else { h - 1 - step };
        let crow = &cost[v * w * nd..(v + 1) * w * nd];
        let srow = &mut sum[v * w * nd..(v + 1) * w * nd];
        let (prev_ref, prev_min_ref) = (&prev, &prev_min);
        cur.par_chunks_mut(CHUNK * nd)
            .zip(srow.par_chunks_mut(CHUNK * nd))
            .zip(cur_min.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(chunk, ((cur_chunk, s_chunk), m_chunk))| {
                for (k, ((cu, su), m)) in cur_chunk
                    .chunks_mut(nd)
                    .zip(s_chunk.chunks_mut(nd))
                    .zip(m_chunk.iter_mut())
                    .enumerate()
                {
                    let u = chunk * CHUNK + k;
                    let c = &crow[u * nd..(u + 1) * nd];
                    let from = u as isize - dx;
                    *m = if step == 0 || from < 0 || from >= w as isize {
                        start_path(c, cu)
                    } else {
                        let f = from as usize;
                        path_step(
                            c,
                            &prev_ref[f * nd..(f + 1) * nd],
                            prev_min_ref[f],
                            cu,
                            p1,
                            p2,
                        )
                    };
                    for (s, &x) in su.iter_mut().zip(cu.iter()) {
                        *s += x as u16;
                    }
                }
            });
        std::mem::swap(&mut prev, &mut cur);
        std::mem::swap(&mut prev_min, &mut cur_min);
    }
}

/// Removes 4-connected regions of fewer than `max_size` pixels whose neighbours differ by at most
/// `range` (isolated mismatches: in occlusions, below min-Z). One flood fill over the image.
pub(super) fn remove_speckles(d: &mut [f32], w: usize, h: usize, max_size: usize, range: f32) {
    let mut region = vec![u32::MAX; w * h];
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for start in 0..w * h {
        if d[start] <= 0.0 || region[start] != u32::MAX {
            continue;
        }
        region[start] = start as u32;
        stack.push(start);
        members.clear();
        while let Some(i) = stack.pop() {
            members.push(i);
            let (u, v) = (i % w, i / w);
            let mut visit = |j: usize| {
                if region[j] == u32::MAX && d[j] > 0.0 && (d[j] - d[i]).abs() <= range {
                    region[j] = start as u32;
                    stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < w {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - w);
            }
            if v + 1 < h {
                visit(i + w);
            }
        }
        if members.len() < max_size {
            for &i in &members {
                d[i] = 0.0;
            }
        }
    }
}

/// Median of nine by a 19-exchange sorting network (Paeth's), branch-free.
#[inline]
pub(super) fn median9(mut p: [f32; 9]) -> f32 {
    let mut sort2 = |a: usize, b: usize| {
        let (x, y) = (p[a], p[b]);
        p[a] = x.min(y);
        p[b] = x.max(y);
    };
    for (a, b) in [
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 1),
        (3, 4),
        (6, 7),
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 3),
        (5, 8),
        (4, 7),
        (3, 6),
        (1, 4),
        (2, 5),
        (4, 7),
        (4, 2),
        (6, 4),
        (4, 2),
    ] {
        sort2(a, b);
    }
    p[4]
}

/// 3×3 median with holes counted as 0: a pixel survives when most of its neighbourhood is valid.
pub(super) fn median3(d: &[f32], w: usize, h: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        if v == 0 || v + 1 >= h {
            return;
        }
        for u in 1..w.saturating_sub(1) {
            if d[v * w + u] <= 0.0 {
                continue;
            }
            let mut t = [0.0f32; 9];
            for (k, tap) in t.iter_mut().enumerate() {
                *tap = d[(v + k / 3 - 1) * w + u + k % 3 - 1];
            }
            row[u] = median9(t);
        }
    });
    out
}
