//! Tiles scheduled on a rayon pool.

use super::{Film, Integrator, RenderError, RenderOptions, RenderStats, TileStats};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Tile side in pixels.
pub const TILE: u32 = 16;

/// Rows of a tile traced together (their primary and shadow rays in one
/// stream, [`super::Integrator::pixels`]).
pub const BAND: u32 = 4;

/// The pool of `threads` threads (0: one a core), made on first use and
/// kept: the frames of an animation, a bench or a viewer reuse its threads,
/// and with them each thread's evaluation stacks, rather than starting new
/// ones every frame.
fn pool(threads: usize) -> Result<Arc<rayon::ThreadPool>, RenderError> {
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

pub(crate) fn render_tiles(
    it: &Integrator,
    w: u32,
    h: u32,
    opts: &RenderOptions,
) -> Result<(Film, RenderStats, usize), RenderError> {
    let tiles: Vec<(u32, u32)> = (0..h.div_ceil(TILE))
        .flat_map(|ty| (0..w.div_ceil(TILE)).map(move |tx| (tx * TILE, ty * TILE)))
        .collect();
    let total = w as u64 * h as u64;
    let done = AtomicU64::new(0);
    let pool = pool(opts.threads)?;
    let threads = pool.current_num_threads();
    let cancelled = || opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let results: Vec<Option<(Vec<super::PixelOut>, TileStats)>> = pool.install(|| {
        tiles
            .par_iter()
            .map(|&(x0, y0)| {
                if cancelled() {
                    return None;
                }
                let mut st = TileStats::default();
                let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
                let mut px = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
                // Rows in bands, checked for cancellation between them: one
                // tile of many samples and steps can take long.
                for j in (y0..y1).step_by(BAND as usize) {
                    if cancelled() {
                        return None;
                    }
                    it.pixels(x0, x1, j, (j + BAND).min(y1), opts.aovs, &mut st, &mut px);
                }
                let n = done.fetch_add(px.len() as u64, Ordering::Relaxed) + px.len() as u64;
                if let Some(p) = opts.progress {
                    p(n, total);
                }
                Some((px, st))
            })
            .collect()
    });
    if cancelled() || results.iter().any(Option::is_none) {
        return Err(RenderError::Cancelled);
    }
    let mut film = Film::new(w, h);
    let mut stats = RenderStats::default();
    for (&(x0, y0), r) in tiles.iter().zip(results) {
        let (px, st) = r.expect("checked above");
        stats.add_tile(&st);
        let x1 = (x0 + TILE).min(w);
        for (k, p) in px.into_iter().enumerate() {
            let (i, j) = (x0 + k as u32 % (x1 - x0), y0 + k as u32 / (x1 - x0));
            let idx = (j * w + i) as usize;
            film.color[idx] = p.color;
            film.depth[idx] = p.depth;
            film.normal[idx] = p.normal;
            film.steps[idx] = p.steps;
        }
    }
    Ok((film, stats, threads))
}
