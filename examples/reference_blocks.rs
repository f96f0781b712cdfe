//! What a reference's variance image says about one block: for each block named on the
//! command line, the block mean (channel sum) of the reference, its standard error from the
//! `.var.exr` (pixels independent), the largest pixel and the share of the block sum carried
//! by the 3 largest pixels, and the largest and median per-pixel relative standard error. A
//! block whose sum rests on a few pixels with a large variance holds fireflies; a smooth block
//! with a small variance has seen no rare events (and says nothing about those it never saw).
//!
//! ```sh
//! cargo run --release --example reference_blocks -- \
//!     ../shared/references/volumetric-caustic_256x256 16:2,12 16:6,11 64:2,0
//! ```
//!
//! A diagnostic, not a test: it asserts nothing.

use pathspace::film::output::read_exr;

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(base) = args.next() else {
        eprintln!("usage: reference_blocks REF_WITHOUT_EXR SIZE:BX,BY...");
        std::process::exit(2);
    };
    let (w, h, img) = match read_exr(std::path::Path::new(&format!("{base}.exr"))) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let (_, _, var) = match read_exr(std::path::Path::new(&format!("{base}.var.exr"))) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    for a in args {
        let Some((b, xy)) = a.split_once(':') else {
            eprintln!("block as SIZE:BX,BY, not {a}");
            continue;
        };
        let Some((bx, by)) = xy.split_once(',') else {
            eprintln!("block as SIZE:BX,BY, not {a}");
            continue;
        };
        let (Ok(b), Ok(bx), Ok(by)) = (b.parse::<u32>(), bx.parse::<u32>(), by.parse::<u32>())
        else {
            eprintln!("block as SIZE:BX,BY, not {a}");
            continue;
        };
        let mut px: Vec<(f64, f64)> = Vec::new();
        for y in by * b..((by + 1) * b).min(h) {
            for x in bx * b..((bx + 1) * b).min(w) {
                let i = (y * w + x) as usize;
                let v = img[i];
                let s = var[i];
                px.push(((v.x + v.y + v.z) as f64, (s.x + s.y + s.z) as f64));
            }
        }
        let n = px.len() as f64;
        let sum: f64 = px.iter().map(|p| p.0).sum();
        let var_mean: f64 = px.iter().map(|p| p.1).sum::<f64>() / (n * n);
        let mut vals: Vec<f64> = px.iter().map(|p| p.0).collect();
        vals.sort_by(|a, b| b.total_cmp(a));
        let mut rel: Vec<f64> = px
            .iter()
            .map(|p| if p.0 > 0.0 { p.1.sqrt() / p.0 } else { 0.0 })
            .collect();
        rel.sort_by(|a, b| a.total_cmp(b));
        println!(
            "{b} px block ({bx}, {by}): mean {:.5} ± {:.2e} ({:.2} %), largest pixel {:.4} (median {:.4}), top-3 share {:.3}, per-pixel relative σ: median {:.3} max {:.3}",
            sum / n,
            var_mean.sqrt(),
            100.0 * var_mean.sqrt() / (sum / n),
            vals[0],
            vals[vals.len() / 2],
            vals.iter().take(3).sum::<f64>() / sum,
            rel[rel.len() / 2],
            rel[rel.len() - 1]
        );
    }
}
