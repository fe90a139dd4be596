//! 3DoF+ view selection: `lfvr select` and the offline tables (`lfvr offline build|merge`).

use crate::cli::*;
use crate::output::*;
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use lightfield::pose::Pose;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub(crate) fn offline_build(args: &OfflineBuild) -> Result<()> {
    use lightfield::select::offline::{OfflineGrid, OfflineTable};
    refuse_inputs_as_output(&args.output, &[&args.dataset])?;
    refuse_existing(&args.output, args.force)?;
    let algo = match args.algo.algorithm() {
        Some(a) if args.algo != SelectAlgo::All => a,
        _ => bail!("--algo must be greedy, optimal, importance or geometry"),
    };
    let rig = crate::data::open_selector(&args.dataset, args.d)?;
    let grid = OfflineGrid::table_4_4();
    let total = grid.len().div_ceil(args.shard.1) as u64;
    let pb = bar(total, "offline sets");
    let names = rig.sources().iter().map(|c| c.name.clone()).collect();
    let table = OfflineTable::precompute(
        grid,
        &format!("{:?}", args.algo).to_lowercase(),
        args.k,
        args.d,
        names,
        args.shard,
        |v| {
            let target = rig.target(&Pose::from_array([v[0], v[1], 0.0, v[2], v[3], 0.0]));
            let masks = rig.masks(&target);
            Ok(rig.select(algo, args.k, &target, &masks, None).views)
        },
        &mut |done, _| pb.set_position(done as u64),
    )?;
    pb.finish_and_clear();
    table.write(&args.output)?;
    println!(
        "wrote {} of {} viewpoint sets (shard {}/{}) to {}",
        table.sets.len(),
        grid.len(),
        args.shard.0,
        args.shard.1,
        args.output.display()
    );
    Ok(())
}

pub(crate) fn offline_merge(args: &OfflineMerge) -> Result<()> {
    use lightfield::select::offline::OfflineTable;
    let inputs: Vec<&Path> = args.parts.iter().map(PathBuf::as_path).collect();
    refuse_inputs_as_output(&args.output, &inputs)?;
    refuse_existing(&args.output, args.force)?;
    let parts = args
        .parts
        .iter()
        .map(|p| OfflineTable::read(p))
        .collect::<Result<Vec<_>, _>>()?;
    let table = OfflineTable::merge(parts).with_context(|| {
        let names: Vec<String> = args.parts.iter().map(|p| p.display().to_string()).collect();
        format!("merging {}", names.join(", "))
    })?;
    table.write(&args.output)?;
    println!(
        "merged {} shards into {} viewpoint sets -> {}",
        args.parts.len(),
        table.sets.len(),
        args.output.display()
    );
    Ok(())
}

pub(crate) fn select(args: &SelectArgs) -> Result<()> {
    use lightfield::select::{self as sel, offline::OfflineTable};
    if args.k == 0 {
        bail!("-k must be at least 1");
    }
    if let Some(dir) = &args.masks {
        let inputs: Vec<&Path> = std::iter::once(args.dataset.as_path())
            .chain(args.offline.as_deref())
            .collect();
        refuse_inputs_as_output(dir, &inputs)?;
        refuse_existing(dir, args.force)?;
    }
    let t = Instant::now();
    let rig = crate::data::open_selector(&args.dataset, args.d)?;
    let target = rig.target(&args.pose);
    let masks = rig.masks(&target);
    let mask_ms = t.elapsed().as_secs_f64() * 1e3;
    let sources = &rig.sources();
    let s = if args.algo == SelectAlgo::Offline {
        let path = args
            .offline
            .as_ref()
            .context("--algo offline needs --offline FILE (from `lfvr offline merge`)")?;
        let t = Instant::now();
        let table = OfflineTable::read(path)?;
        let names: Vec<&str> = sources.iter().map(|c| c.name.as_str()).collect();
        if table
            .views
            .iter()
            .map(String::as_str)
            .ne(names.iter().copied())
        {
            bail!(
                "{}: the table was made for views {:?}, the dataset has {:?}",
                path.display(),
                table.views,
                names
            );
        }
        let [x, y, _, yaw, pitch, _] = args.pose.to_array();
        let views = table
            .lookup([x, y, yaw, pitch])
            .with_context(|| {
                format!(
                    "{}: the table has no set for the viewpoint nearest to the pose",
                    path.display()
                )
            })?
            .to_vec();
        sel::Selection::measure(&masks, views, t)
    } else {
        let algo = args
            .algo
            .algorithm()
            .context("the offline algorithm needs --offline FILE")?;
        rig.select(algo, args.k, &target, &masks, None)
    };
    if let Some(dir) = &args.masks {
        lightfield::atomic::write_dir_with(dir, args.force, |tmp| {
            for (c, m) in sources.iter().zip(&masks) {
                m.save_png(&tmp.join(format!("{}.png", c.name)))?;
            }
            Ok(())
        })?;
    }
    let names: Vec<&str> = s.views.iter().map(|&i| sources[i].name.as_str()).collect();
    let select_ms = s.time.as_secs_f64() * 1e3;
    println!(
        "{:?} k = {} d = {}: views {} cover {:.3} % of the target; masks {mask_ms:.1} ms, selection {select_ms:.3} ms",
        args.algo,
        args.k,
        args.d,
        names.join(", "),
        100.0 * s.coverage
    );
    if args.json {
        let j = serde_json::json!({
            "algo": format!("{:?}", args.algo).to_lowercase(),
            "k": args.k,
            "d": args.d,
            "views": names,
            "coverage": 100.0 * s.coverage,
            "mask_ms": mask_ms,
            "select_ms": select_ms,
        });
        println!("{j}");
    }
    Ok(())
}
