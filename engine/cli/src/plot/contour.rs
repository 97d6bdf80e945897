//! Contour lines of a scalar field on a rectangular grid, by marching
//! squares, joined into polylines.

/// The contour lines at `level` of `values[i][j]`, the field at
/// `(xs[i], ys[j])`. Cells with a non-finite corner are skipped; saddle
/// cells are resolved by the mean of their corners. Each line is a polyline;
/// a closed one repeats its first point at its end.
pub(crate) fn contour_lines(
    xs: &[f64],
    ys: &[f64],
    values: &[Vec<f64>],
    level: f64,
) -> Vec<Vec<(f64, f64)>> {
    let (nx, ny) = (xs.len(), ys.len());
    if nx < 2 || ny < 2 || !level.is_finite() {
        return Vec::new();
    }
    let v = |i: usize, j: usize| values[i][j];
    // Edges: horizontal (i, j)–(i+1, j) is 2(i·ny + j), vertical
    // (i, j)–(i, j+1) is 2(i·ny + j) + 1.
    let h_edge = |i: usize, j: usize| 2 * (i * ny + j);
    let v_edge = |i: usize, j: usize| 2 * (i * ny + j) + 1;
    let point = |(ia, ja): (usize, usize), (ib, jb): (usize, usize)| {
        let (va, vb) = (v(ia, ja), v(ib, jb));
        let t = (level - va) / (vb - va);
        (
            xs[ia] + t * (xs[ib] - xs[ia]),
            ys[ja] + t * (ys[jb] - ys[ja]),
        )
    };
    // Segments as (edge, point) pairs.
    let mut segments: Vec<[(usize, (f64, f64)); 2]> = Vec::new();
    for i in 0..nx - 1 {
        for j in 0..ny - 1 {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let vals = corners.map(|(a, b)| v(a, b));
            if vals.iter().any(|x| !x.is_finite()) {
                continue;
            }
            let above = vals.map(|x| x >= level);
            // Edges in order: bottom, right, top, left.
            let edges = [
                (h_edge(i, j), corners[0], corners[1]),
                (v_edge(i + 1, j), corners[1], corners[2]),
                (h_edge(i, j + 1), corners[3], corners[2]),
                (v_edge(i, j), corners[0], corners[3]),
            ];
            let crossed = [
                above[0] != above[1],
                above[1] != above[2],
                above[3] != above[2],
                above[0] != above[3],
            ];
            let cross: Vec<usize> = (0..4).filter(|&e| crossed[e]).collect();
            let at = |e: usize| (edges[e].0, point(edges[e].1, edges[e].2));
            match cross.len() {
                2 => segments.push([at(cross[0]), at(cross[1])]),
                4 => {
                    let centre = vals.iter().sum::<f64>() / 4.0;
                    if (centre >= level) == above[0] {
                        // The corners 1 and 3 are cut off.
                        segments.push([at(0), at(1)]);
                        segments.push([at(2), at(3)]);
                    } else {
                        segments.push([at(3), at(0)]);
                        segments.push([at(1), at(2)]);
                    }
                }
                _ => {}
            }
        }
    }
    join(segments, 2 * nx * ny)
}

/// Joins segments that share an edge into polylines.
fn join(segments: Vec<[(usize, (f64, f64)); 2]>, n_edges: usize) -> Vec<Vec<(f64, f64)>> {
    const NONE: usize = usize::MAX;
    let mut at_edge = vec![[NONE; 2]; n_edges];
    for (k, s) in segments.iter().enumerate() {
        for (e, _) in s {
            let slot = &mut at_edge[*e];
            if slot[0] == NONE {
                slot[0] = k;
            } else {
                slot[1] = k;
            }
        }
    }
    let mut used = vec![false; segments.len()];
    let other = |slot: [usize; 2], k: usize| {
        if slot[0] == k {
            slot[1]
        } else {
            slot[0]
        }
    };
    // Walks from segment `k` out through its end at `edge`.
    let walk = |start: usize, edge: usize, used: &mut Vec<bool>| -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        let mut k = start;
        let mut edge = edge;
        loop {
            let next = other(at_edge[edge], k);
            if next == NONE || used[next] {
                break;
            }
            used[next] = true;
            let s = &segments[next];
            let (far_edge, far_point) = if s[0].0 == edge { s[1] } else { s[0] };
            out.push(far_point);
            k = next;
            edge = far_edge;
        }
        out
    };
    let mut lines = Vec::new();
    for k in 0..segments.len() {
        if used[k] {
            continue;
        }
        used[k] = true;
        let [(ea, pa), (eb, pb)] = segments[k];
        let forward = walk(k, eb, &mut used);
        let closed = forward
            .last()
            .is_some_and(|&p| p == pa && forward.len() > 1);
        let mut line = Vec::new();
        if !closed {
            let mut backward = walk(k, ea, &mut used);
            backward.reverse();
            line.extend(backward);
        }
        line.push(pa);
        line.push(pb);
        line.extend(forward);
        lines.push(line);
    }
    lines
}

/// About `n` round levels strictly inside `(lo, hi)`; symmetric about 0 and
/// including it when `centred`.
pub(crate) fn auto_levels(lo: f64, hi: f64, n: usize, centred: bool) -> Vec<f64> {
    if lo.is_nan() || hi.is_nan() || hi <= lo || n == 0 {
        return Vec::new();
    }
    let (ticks, _) = super::axes::linear_ticks(lo, hi, n + 1);
    let inside: Vec<f64> = ticks
        .into_iter()
        .filter(|&t| t > lo + 1e-9 * (hi - lo) && t < hi - 1e-9 * (hi - lo))
        .collect();
    if centred {
        let mut v: Vec<f64> = inside.iter().map(|t| t.abs()).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        let mut out: Vec<f64> = v.iter().rev().map(|t| -t).filter(|&t| t != 0.0).collect();
        out.extend(v);
        out
    } else {
        inside
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_is_one_closed_line() {
        let xs: Vec<f64> = (0..21).map(|i| -1.0 + 0.1 * i as f64).collect();
        let values: Vec<Vec<f64>> = xs
            .iter()
            .map(|x| xs.iter().map(|y| x * x + y * y).collect())
            .collect();
        let lines = contour_lines(&xs, &xs, &values, 0.25);
        assert_eq!(lines.len(), 1);
        let line = &lines[0];
        assert_eq!(line.first(), line.last());
        for (x, y) in line {
            let r = (x * x + y * y).sqrt();
            assert!((r - 0.5).abs() < 0.02, "{r}");
        }
    }

    #[test]
    fn open_line_and_missing_cells() {
        let xs = [0.0, 1.0, 2.0];
        let ys = [0.0, 1.0, 2.0];
        let values = vec![
            vec![0.0, 0.0, 0.0],
            vec![1.0, 1.0, f64::NAN],
            vec![2.0, 2.0, 2.0],
        ];
        let lines = contour_lines(&xs, &ys, &values, 0.5);
        assert_eq!(lines.len(), 1);
        for (x, _) in &lines[0] {
            assert!((x - 0.5).abs() < 1e-12);
        }
    }

    #[test]
    fn centred_levels() {
        let l = auto_levels(-1.0, 1.0, 8, true);
        assert!(l.contains(&0.0));
        let n = l.len();
        for k in 0..n {
            assert!((l[k] + l[n - 1 - k]).abs() < 1e-12);
        }
    }
}
