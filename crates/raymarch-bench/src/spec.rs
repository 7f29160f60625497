//! What to benchmark: scene files, and generated scenes named `family:count`.

use crate::BenchError;
use raymarch::generate::{self, Family};
use raymarch::scene::{self, Scene};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Seed of generated scenes when the spec names none: fixed, so runs compare.
pub const DEFAULT_SEED: u64 = 1;

/// Most objects a generated scene may have.
pub const MAX_GENERATED: usize = 10_000_000;

/// A scene to benchmark.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneSpec {
    /// A scene file (JSON).
    File(PathBuf),
    /// The library's built-in showcase (used when `scenes/` is missing).
    Showcase,
    /// A scene made by [`raymarch::generate::generate`].
    Generated {
        /// The generator family.
        family: Family,
        /// Number of objects (the ground plane comes on top).
        count: usize,
        /// Random seed.
        seed: u64,
    },
}

/// The name of a generator family as the command line spells it.
pub fn family_name(f: Family) -> &'static str {
    f.name()
}

impl std::str::FromStr for SceneSpec {
    type Err = String;

    /// `random:1000`, `city:100:7`, `chain:500` (family, count, optional seed; any
    /// [`Family`]), or a file path.
    fn from_str(s: &str) -> Result<SceneSpec, String> {
        if let Some((fam, rest)) = s.split_once(':') {
            if let Ok(family) = fam.parse::<Family>() {
                let (count, seed) = match rest.split_once(':') {
                    Some((c, seed)) => (c, Some(seed)),
                    None => (rest, None),
                };
                let count: usize = count
                    .parse()
                    .map_err(|_| format!("{s:?}: the count {count:?} is not a whole number"))?;
                if count == 0 || count > MAX_GENERATED {
                    return Err(format!("{s:?}: the count must be in 1..={MAX_GENERATED}, got {count}"));
                }
                let seed = match seed {
                    Some(x) => x
                        .parse()
                        .map_err(|_| format!("{s:?}: the seed {x:?} is not a whole number"))?,
                    None => DEFAULT_SEED,
                };
                return Ok(SceneSpec::Generated { family, count, seed });
            }
        }
        if s.is_empty() {
            return Err("empty scene spec".into());
        }
        Ok(SceneSpec::File(PathBuf::from(s)))
    }
}

impl std::fmt::Display for SceneSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SceneSpec::File(p) => write!(f, "{}", p.display()),
            SceneSpec::Showcase => f.write_str("built-in showcase"),
            SceneSpec::Generated { family, count, seed } => write!(f, "{}:{count}:{seed}", family_name(*family)),
        }
    }
}

/// A frame size for every scene, or `None` for each scene's own.
pub type FrameSize = Option<(u32, u32)>;

/// Parses `--size`: `WxH` (e.g. `320x180`), or `scene` for each scene's own size.
pub fn parse_size(s: &str) -> Result<FrameSize, String> {
    if s == "scene" {
        return Ok(None);
    }
    let err = || format!("expected WxH (e.g. 320x180) or `scene`, got {s:?}");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(err)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| err())?, h.parse().map_err(|_| err())?);
    if w == 0 || h == 0 {
        return Err(format!("the size must be positive, got {s:?}"));
    }
    Ok(Some((w, h)))
}

/// The default scenes: every `*.json` in `dir` (sorted; the built-in
/// showcase when there is none), then `random:10`, `random:100` and `random:1000`.
pub fn default_scenes(dir: &Path) -> Vec<SceneSpec> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "json") && p.is_file())
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    let mut out: Vec<SceneSpec> = files.into_iter().map(SceneSpec::File).collect();
    if out.is_empty() {
        out.push(SceneSpec::Showcase);
    }
    for count in [10, 100, 1000] {
        out.push(SceneSpec::Generated {
            family: Family::Random,
            count,
            seed: DEFAULT_SEED,
        });
    }
    out
}

/// A parsed scene, ready to compile.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// Short name for tables and chart files: the file stem, or `random-1000`.
    pub name: String,
    /// Where it came from: the path, or `generated random:1000 seed 1`.
    pub source: String,
    /// The scene.
    pub scene: Scene,
    /// Seconds to read (or generate), parse and validate it.
    pub load_seconds: f64,
}

impl SceneSpec {
    /// Reads or generates, parses and validates the scene.
    pub fn load(&self) -> Result<LoadedScene, BenchError> {
        self.load_with(&scene::LoadOptions::default())
    }

    /// [`SceneSpec::load`], a scene file with `options`.
    pub fn load_with(&self, options: &scene::LoadOptions) -> Result<LoadedScene, BenchError> {
        let start = Instant::now();
        let bad = |e: scene::SceneError| BenchError::Scene(self.to_string(), e.to_string());
        let (name, source, scene) = match self {
            SceneSpec::File(p) => {
                let scene = scene::load_with(p, options).map_err(bad)?;
                let name = p
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| p.display().to_string());
                (name, p.display().to_string(), scene)
            }
            SceneSpec::Showcase => {
                let scene = scene::parse(raymarch::scenes::SHOWCASE).map_err(bad)?;
                ("showcase".into(), "built-in showcase".into(), scene)
            }
            SceneSpec::Generated { family, count, seed } => {
                let text = generate::generate(*family, *count, *seed);
                let scene = scene::parse(&text).map_err(bad)?;
                let fam = family_name(*family);
                let name = if *seed == DEFAULT_SEED {
                    format!("{fam}-{count}")
                } else {
                    format!("{fam}-{count}-s{seed}")
                };
                (name, format!("generated {fam}:{count} seed {seed}"), scene)
            }
        };
        Ok(LoadedScene {
            name,
            source,
            scene,
            load_seconds: start.elapsed().as_secs_f64(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse() {
        assert_eq!(
            "random:1000".parse::<SceneSpec>(),
            Ok(SceneSpec::Generated {
                family: Family::Random,
                count: 1000,
                seed: DEFAULT_SEED
            })
        );
        assert_eq!(
            "city:10:7".parse::<SceneSpec>(),
            Ok(SceneSpec::Generated {
                family: Family::City,
                count: 10,
                seed: 7
            })
        );
        assert_eq!(
            "scenes/showcase.json".parse::<SceneSpec>(),
            Ok(SceneSpec::File("scenes/showcase.json".into()))
        );
        for f in Family::ALL {
            let spec = format!("{}:30:2", f.name());
            assert_eq!(
                spec.parse::<SceneSpec>(),
                Ok(SceneSpec::Generated {
                    family: f,
                    count: 30,
                    seed: 2
                })
            );
            assert_eq!(spec.parse::<SceneSpec>().unwrap().to_string(), spec);
        }
        assert!("blob:0".parse::<SceneSpec>().is_err());
        assert!("blob:many".parse::<SceneSpec>().is_err());
        assert!("random:10:x".parse::<SceneSpec>().is_err());
        // Not a family: a file name with a colon.
        assert_eq!(
            "odd:name.json".parse::<SceneSpec>(),
            Ok(SceneSpec::File("odd:name.json".into()))
        );
    }

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("320x180"), Ok(Some((320, 180))));
        assert_eq!(parse_size("scene"), Ok(None));
        for bad in ["320", "0x10", "ax2", "10x"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn defaults_end_with_the_random_scenes() {
        let d = default_scenes(Path::new("/nonexistent-dir"));
        assert_eq!(d[0], SceneSpec::Showcase);
        assert_eq!(d.len(), 4);
        assert_eq!(d[3].to_string(), "random:1000:1");
    }
}
