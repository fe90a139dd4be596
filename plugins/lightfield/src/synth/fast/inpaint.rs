//! Step 4 of the fast path: the reference's inpainting, only at uncovered pixels, rows in
//! parallel.

use super::*;

/// The reference's inpainting (step 5 of the synthesizer's docs) computed only where it is
/// needed: the nearest covered pixels above and below come from two column sweeps (one per
/// thread), left and right from a sweep of each row; the fills are gathered, rows in parallel,
/// and then written.
pub(super) fn inpaint(
    color: &mut RgbImage,
    depth: &mut [f32],
    covered: &[bool],
    (wrap, how): (bool, Inpaint),
    [up, down]: &mut [Vec<u32>; 2],
) {
    if how == Inpaint::None || !covered.contains(&true) || !covered.contains(&false) {
        return;
    }
    let (w, h) = (color.width, color.height);
    const NONE: u32 = u32::MAX;
    // Per uncovered pixel, the row of the nearest covered pixel above (below) in its column:
    // the row of the pixel above (below) if that one is covered, else that pixel's own
    // nearest. Only the uncovered pixels are visited, in rows with holes, and only they are
    // written and read, so the buffers are kept from frame to frame without clearing.
    up.resize(w * h, NONE);
    down.resize(w * h, NONE);
    // The rows with holes, found once for the two sweeps and the fills.
    let holed: Vec<usize> = (0..h)
        .filter(|&y| covered[y * w..(y + 1) * w].contains(&false))
        .collect();
    let nearest = |near: &mut [u32], rows: &mut dyn Iterator<Item = &usize>, below: bool| {
        for &y in rows {
            let edge = if below { y + 1 == h } else { y == 0 };
            for x in (0..w).filter(|&x| !covered[y * w + x]) {
                let p = y * w + x;
                near[p] = if edge {
                    NONE
                } else {
                    let q = if below { p + w } else { p - w };
                    if covered[q] { (q / w) as u32 } else { near[q] }
                };
            }
        }
    };
    rayon::join(
        || nearest(up, &mut holed.iter(), false),
        || nearest(down, &mut holed.iter().rev(), true),
    );
    let (up, down) = (&*up, &*down);
    let (src_c, src_z) = (&*color, &*depth);
    let fills: Vec<(usize, [f32; 3], f32)> = holed
        .par_iter()
        .flat_map_iter(|&y| {
            let row = &covered[y * w..(y + 1) * w];
            let mut fills = Vec::new();
            fill_row(y, w, row, wrap, how, up, down, src_c, src_z, &mut fills);
            fills
        })
        .collect();
    for (p, c, z) in fills {
        color.data[3 * p..3 * p + 3].copy_from_slice(&c);
        depth[p] = z;
    }
}

/// The fills of row `y`'s uncovered pixels.
#[allow(clippy::too_many_arguments)]
pub(super) fn fill_row(
    y: usize,
    w: usize,
    row: &[bool],
    wrap: bool,
    how: Inpaint,
    up: &[u32],
    down: &[u32],
    color: &RgbImage,
    depth: &[f32],
    fills: &mut Vec<(usize, [f32; 3], f32)>,
) {
    let wi = w as i64;
    let first = row.iter().position(|&c| c).map(|x| x as i64);
    let last = row.iter().rposition(|&c| c).map(|x| x as i64);
    // Nearest covered column to the right of each pixel (a column past the row's end when it
    // wraps), from a backward sweep.
    let mut right = vec![None; w];
    let mut next = if wrap { first.map(|f| f + wi) } else { None };
    for x in (0..w).rev() {
        if row[x] {
            next = Some(x as i64);
        } else {
            right[x] = next;
        }
    }
    let mut prev = if wrap { last.map(|l| l - wi) } else { None };
    for x in 0..w {
        if row[x] {
            prev = Some(x as i64);
            continue;
        }
        let p = y * w + x;
        let xi = x as i64;
        let vert = |r: u32| {
            (r != u32::MAX).then(|| {
                (
                    r as usize * w + x,
                    (r as i64 - y as i64).unsigned_abs() as u32,
                )
            })
        };
        let cand: [Option<(usize, u32)>; 4] = [
            prev.map(|l| (y * w + l.rem_euclid(wi) as usize, (xi - l) as u32)),
            right[x].map(|r| (y * w + r.rem_euclid(wi) as usize, (r - xi) as u32)),
            vert(up[p]),
            vert(down[p]),
        ];
        if let Some((c, z)) = fill(&cand, how, color, depth) {
            fills.push((p, c, z));
        }
    }
}
