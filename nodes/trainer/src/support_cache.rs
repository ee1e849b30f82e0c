//! The support test's threshold, computed once per log: it is the percentile of the log's own k-NN
//! distances, O(n²) in the log's joint actions (minutes for a 1,000-episode log), and the same for every
//! policy evaluated against that log. Cached in the system temp folder, keyed by the bag's files (path, size,
//! modification time), k, the percentile and the action count; a cached value is the very number `new`
//! computed, so the OOD ratios do not change.

use aeris_learn::evaluation::JointActionSupport;
use anyhow::{Context, Result};
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

fn cache_file(bag: &Path, k: usize, percentile: f64, n: usize) -> Result<PathBuf> {
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    let bag = bag.canonicalize().with_context(|| format!("resolving {}", bag.display()))?;
    bag.hash(&mut hasher);
    let mut files: Vec<PathBuf> = if bag.is_dir() {
        std::fs::read_dir(&bag)?.filter_map(|e| e.ok().map(|e| e.path())).collect()
    } else {
        vec![bag.clone()]
    };
    files.sort();
    for f in files {
        let meta = std::fs::metadata(&f)?;
        (f, meta.len(), meta.modified().ok()).hash(&mut hasher);
    }
    (k, percentile.to_bits(), n).hash(&mut hasher);
    Ok(std::env::temp_dir().join("aeris-support-threshold").join(format!("{:016x}.bits", hasher.finish())))
}

/// The support test of `actions` (the joint actions of `bag`), its threshold from the cache when there.
pub fn support(bag: &Path, actions: &[Vec<f32>], k: usize, percentile: f64) -> Result<JointActionSupport> {
    let path = cache_file(bag, k, percentile, actions.len())?;
    // Stored as the f64's bits, so the value read back is exactly the one computed.
    let cached = std::fs::read_to_string(&path).ok().and_then(|t| t.trim().parse::<u64>().ok()).map(f64::from_bits);
    if let Some(threshold) = cached.filter(|t| t.is_finite()) {
        return Ok(JointActionSupport::with_threshold(actions, k, percentile, threshold)?);
    }
    let support = JointActionSupport::new(actions, k, percentile)?;
    // A cache that cannot be written only costs time next run.
    if let Some(dir) = path.parent() {
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        let written = std::fs::create_dir_all(dir)
            .and_then(|_| std::fs::write(&tmp, support.threshold.to_bits().to_string()))
            .and_then(|_| std::fs::rename(&tmp, &path));
        if let Err(e) = written {
            eprintln!("trainer: support threshold not cached ({}): {e}", path.display());
        }
    }
    Ok(support)
}
