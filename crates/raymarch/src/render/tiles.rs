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
    let mut stats = RenderStats::default();
    for (_, st) in results.iter().flatten() {
        stats.add_tile(st);
    }
    // The tiles into the film, a row of tiles (TILE rows of the film) a task.
    let mut film = Film::new(w, h);
    let (row, cols) = ((TILE * w) as usize, w.div_ceil(TILE) as usize);
    let f = &mut film;
    pool.install(|| {
        (f.color.par_chunks_mut(row).zip(f.depth.par_chunks_mut(row)))
            .zip(f.normal.par_chunks_mut(row).zip(f.steps.par_chunks_mut(row)))
            .zip(results.par_chunks(cols))
            .for_each(|(((color, depth), (normal, steps)), tiles)| {
                for (tx, r) in tiles.iter().enumerate() {
                    let (px, _) = r.as_ref().expect("checked above");
                    let x0 = tx as u32 * TILE;
                    let tw = (x0 + TILE).min(w) - x0;
                    for (k, p) in px.iter().enumerate() {
                        let idx = (k as u32 / tw * w + x0 + k as u32 % tw) as usize;
                        color[idx] = p.color;
                        depth[idx] = p.depth;
                        normal[idx] = p.normal;
                        steps[idx] = p.steps;
                    }
                }
            });
    });
    Ok((film, stats, threads))
}
