//! The image in bands of rows, scheduled on a rayon pool, each written
//! straight into the film.

use super::{BandBuffers, BandOut, Film, Integrator, RenderError, RenderOptions, RenderStats, TileStats};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Width in pixels of the blocks whose rays are traced together.
pub const TILE: u32 = 8;

/// Rows of a block traced together (their primary and shadow rays in one
/// stream, [`super::Integrator::pixels`]). A render task takes these rows
/// across the whole image, block by block, and writes them into its slice
/// of the film.
pub const BAND: u32 = 8;

/// The pool of `threads` threads (0: one a core), made on first use and
/// kept: the frames of an animation, a bench or a viewer reuse its threads,
/// and with them each thread's evaluation stacks, rather than starting new
/// ones every frame.
pub(super) fn pool(threads: usize) -> Result<Arc<rayon::ThreadPool>, RenderError> {
    static POOLS: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = pools.iter().find(|(n, _)| *n == threads) {
        return Ok(p.clone());
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| RenderError::Threads(threads, e.to_string()))?;
    let p = Arc::new(p);
    pools.push((threads, p.clone()));
    Ok(p)
}

/// Renders every pixel of `film` (all four of its layers are written) and
/// returns the stats and the threads used.
pub(crate) fn render_tiles(
    it: &Integrator,
    film: &mut Film,
    opts: &RenderOptions,
) -> Result<(RenderStats, usize), RenderError> {
    let (w, h) = (film.width, film.height);
    let total = w as u64 * h as u64;
    let done = AtomicU64::new(0);
    let pool = pool(opts.threads)?;
    let threads = pool.current_num_threads();
    let cancelled = || opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let rows = (BAND * w) as usize;
    let f = film;
    let results: Vec<Option<TileStats>> = pool.install(|| {
        (f.color.par_chunks_mut(rows).zip(f.depth.par_chunks_mut(rows)))
            .zip(f.normal.par_chunks_mut(rows).zip(f.steps.par_chunks_mut(rows)))
            .enumerate()
            .map_init(
                BandBuffers::default,
                |buffers, (k, ((color, depth), (normal, steps)))| {
                    let mut st = TileStats::default();
                    let mut out = BandOut {
                        color,
                        depth,
                        normal,
                        steps,
                        width: w,
                    };
                    let y0 = k as u32 * BAND;
                    let y1 = (y0 + BAND).min(h);
                    // Checked for cancellation block by block: one block of
                    // many samples and steps can take long.
                    for x0 in (0..w).step_by(TILE as usize) {
                        if cancelled() {
                            return None;
                        }
                        it.pixels(x0, (x0 + TILE).min(w), y0, y1, opts.aovs, &mut st, buffers, &mut out);
                    }
                    let px = ((y1 - y0) * w) as u64;
                    let n = done.fetch_add(px, Ordering::Relaxed) + px;
                    if let Some(p) = opts.progress {
                        p(n, total);
                    }
                    Some(st)
                },
            )
            .collect()
    });
    if cancelled() || results.iter().any(Option::is_none) {
        return Err(RenderError::Cancelled);
    }
    let mut stats = RenderStats::default();
    for st in results.iter().flatten() {
        stats.add_tile(st);
    }
    Ok((stats, threads))
}
