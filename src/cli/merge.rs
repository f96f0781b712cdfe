//! `pathspace merge PART... -o final.exr`: combines the partial films of the N shards of one
//! render (`render --shard I/N` writes `<output>.part` beside the shard's image; an argument
//! ending in `.exr` names the image and finds the `.part` beside it).
//!
//! Every shard must be a finished partial film with the same settings hash and shard count,
//! each index 0..N once; missing, repeated and mismatched shards are reported by index, all at
//! once. Sums are added in shard-index order (pixel sums, squared sums, counts and splats for
//! the pixel driver; MLT splat sums and mutation counts, scaled by the shared bootstrap
//! constant b at the end), so a merge is reproducible bit for bit; it equals a render of all
//! samples on one machine up to the order of the f64 additions (see docs/cluster.md).

use clap::Args;
use pathspace::checkpoint::{beside, read, EstimatorState, FileKind, StateFile};
use pathspace::film::output::{write_exr, write_png};
use pathspace::film::Film;
use pathspace::integrators::markov::direct::DirectComponent;
use pathspace::integrators::markov::variance::GroupSums;
use pathspace::integrators::markov::{mlt_image_film, MltSnapshot};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The shards' partial films (`<shard output>.part`) or the shards' images beside them.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// The merged image (a PNG preview is written beside it).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Exposure of the PNG preview, in stops.
    #[arg(long, default_value_t = 0.0)]
    pub exposure: f32,
    /// Also write the variance of each pixel's mean as <output>.var.exr (MLT: batch means over
    /// groups of chains).
    #[arg(long)]
    pub variance: bool,
    #[arg(short, long)]
    pub quiet: bool,
}

/// A shard's image (`*.exr`) stands for the partial film beside it; any other path is read
/// as it is.
fn part_path(p: &Path) -> PathBuf {
    if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr")) {
        beside(p, ".part")
    } else {
        p.to_path_buf()
    }
}

/// Checks that `files` are the N shards of one render; returns them ordered by index.
/// `problems` are earlier ones (unreadable files), reported with the rest.
pub fn check_shards(
    files: Vec<(PathBuf, StateFile)>,
    mut problems: Vec<String>,
) -> Result<Vec<(PathBuf, StateFile)>, String> {
    let Some((p0, f0)) = files.first() else {
        problems.push("no readable shard".into());
        return Err(format!("merge refused:\n  {}", problems.join("\n  ")));
    };
    let (hash, n) = (f0.header.settings_hash.clone(), f0.header.shard.1);
    let mut slots: Vec<Option<(PathBuf, StateFile)>> = (0..n).map(|_| None).collect();
    for (path, f) in files.iter().cloned() {
        let (i, ni) = f.header.shard;
        if f.header.kind != FileKind::Partial {
            problems.push(format!(
                "shard {i} ({}): a checkpoint of an unfinished render, not a finished shard",
                path.display()
            ));
            continue;
        }
        if ni != n {
            problems.push(format!(
                "shard {i} ({}): one of {ni} shards, but {} is one of {n}",
                path.display(),
                p0.display()
            ));
            continue;
        }
        if f.header.settings_hash != hash {
            problems.push(format!(
                "shard {i} ({}): made with different settings (hash {}, settings [{}]) than {} (hash {hash}, settings [{}])",
                path.display(),
                f.header.settings_hash,
                f.header.settings,
                p0.display(),
                f0.header.settings
            ));
            continue;
        }
        match &slots[i as usize] {
            Some((other, _)) => problems.push(format!(
                "shard {i}: given twice ({} and {})",
                other.display(),
                path.display()
            )),
            None => slots[i as usize] = Some((path, f)),
        }
    }
    let missing: Vec<String> = (0..n)
        .filter(|&i| slots[i as usize].is_none())
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        problems.push(format!(
            "missing shard{} {} of {n}",
            if missing.len() > 1 { "s" } else { "" },
            missing.join(", ")
        ));
    }
    if !problems.is_empty() {
        return Err(format!("merge refused:\n  {}", problems.join("\n  ")));
    }
    Ok(slots.into_iter().flatten().collect())
}

/// Adds the shards' films in index order; returns the film of the whole render.
pub fn combine(shards: &[(PathBuf, StateFile)]) -> Result<Film, String> {
    let first = &shards[0].1;
    let (w, h) = (first.film.width, first.film.height);
    let mut film = Film::new(w, h);
    let mut mlt: Option<(f64, u64)> = None;
    // The batch-means groups' sums (None once a shard lacks them: then no variance).
    let mut groups: Option<Option<GroupSums>> = None;
    // The direct component rendered apart (`direct_samples`), which shard 0 alone holds.
    let mut direct: Option<DirectComponent> = None;
    for (path, f) in shards {
        if f.film.width != w || f.film.height != h {
            return Err(format!("{}: film size differs", path.display()));
        }
        match &f.header.estimator {
            EstimatorState::Pixel(_) => {}
            EstimatorState::Pssmlt(v) => {
                let snap: MltSnapshot = serde_json::from_value(v.clone())
                    .map_err(|e| format!("{}: MLT state: {e}", path.display()))?;
                let (b, m) = mlt.get_or_insert((snap.b, 0));
                if b.to_bits() != snap.b.to_bits() {
                    return Err(format!(
                        "{}: bootstrap constant b = {} differs from the other shards' {b}",
                        path.display(),
                        snap.b
                    ));
                }
                *m += snap.mutations_done();
                if let Some(d) = snap.direct.clone() {
                    if direct.is_some() {
                        return Err(format!(
                            "{}: a second shard holding the direct component",
                            path.display()
                        ));
                    }
                    direct = Some(d);
                }
                let pixels = w as usize * h as usize;
                let mine = snap
                    .groups
                    .fits(snap.n_chains, pixels)
                    .then_some(snap.groups);
                groups = Some(match (groups.take(), mine) {
                    (None, g) => g,
                    (Some(Some(mut a)), Some(b)) => a.merge(&b).ok().map(|()| a),
                    (Some(_), _) => None,
                });
            }
        }
        film.add_sums(&f.film);
    }
    if let Some((b, m)) = mlt {
        let crop = first.header.crop;
        let groups = groups.flatten().unwrap_or_default();
        film = mlt_image_film(&film.splat, w, h, crop, b, m, &groups);
        if let Some(d) = &direct {
            d.add_to(&mut film);
        }
    }
    Ok(film)
}

pub fn run(args: MergeArgs) -> Result<ExitCode, String> {
    let mut files = Vec::new();
    let mut unreadable = Vec::new();
    for p in &args.parts {
        let path = part_path(p);
        match read(&path) {
            Ok(f) => files.push((path, f)),
            // E.g. the image of an interrupted shard, which has a checkpoint but no partial film.
            Err(e) => unreadable.push(e.to_string()),
        }
    }
    let shards = check_shards(files, unreadable)?;
    let film = combine(&shards)?;
    let crop = shards[0].1.header.crop;
    let (w, h) = (crop.2, crop.3);
    let image = film.crop(&film.image(), crop);
    write_exr(&args.output, w, h, &image).map_err(|e| e.to_string())?;
    write_png(
        &args.output.with_extension("png"),
        w,
        h,
        &image,
        args.exposure,
    )
    .map_err(|e| e.to_string())?;
    if args.variance {
        write_exr(
            &args.output.with_extension("var.exr"),
            w,
            h,
            &film.crop(&film.variance_of_mean(), crop),
        )
        .map_err(|e| e.to_string())?;
    }
    if !args.quiet {
        let (lo, hi) = film.spp_range_in(crop);
        eprintln!(
            "merged {} shards of '{}' (settings hash {}) into {}: {} spp",
            shards.len(),
            shards[0].1.header.integrator,
            shards[0].1.header.settings_hash,
            args.output.display(),
            if lo == hi {
                lo.to_string()
            } else {
                format!("{lo}–{hi}")
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}
