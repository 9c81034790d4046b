//! Writes the bench results: `bench/rows.csv`, `bench/rows.json`, the plots and
//! `BENCHMARKS.md`, all generated from the rows (no number is typed by hand).

use super::plot::{self, Series};
use super::{pareto, time_to_error, BenchOptions, Row};
use staa::{Error, Result};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The machine, in one line: CPU model, logical cores available, memory.
pub fn machine_description() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string()))
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("MemTotal")).and_then(|l| l.split_whitespace().nth(1)).and_then(|k| k.parse::<f64>().ok()))
        .map(|kb| format!("{:.0} GiB", kb / 1048576.0))
        .unwrap_or_else(|| "? GiB".into());
    format!("{cpu}, {cores} cores available, {mem} memory")
}

/// Today's UTC date as YYYY-MM-DD (civil-from-days, no dependency).
fn today() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let z = (secs / 86400) as i64 + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    format!("{:04}-{:02}-{:02}", if m <= 2 { y + 1 } else { y }, m, d)
}

fn git_commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

fn f(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.prec$}"),
        Some(x) if x.is_infinite() => "∞".into(),
        _ => "—".into(),
    }
}

fn e(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.2e}"),
        _ => "—".into(),
    }
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|err| Error::write(path, err))
}

fn csv(rows: &[Row]) -> String {
    let mut s = String::from("suite,scene,label,method,accel,settings,seconds,seconds_min,seconds_max,rmse,rmse_raw,psnr,visibility_per_nonbg_pixel,shading_per_nonbg_pixel,candidates_per_visibility_sample,solved_per_visibility_sample,empty_per_visibility_sample,ideal_per_visibility_sample,spans_per_visibility_sample,aov_seconds,x,triangles,accel_build_seconds,rmse_clamped\n");
    let o = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},\"{}\",{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.suite,
            r.scene,
            r.label,
            r.method,
            r.accel,
            r.settings,
            r.seconds,
            r.seconds_min,
            r.seconds_max,
            o(r.rmse),
            o(r.rmse_raw),
            o(r.psnr),
            o(r.visibility_per_nonbg_pixel),
            o(r.shading_per_nonbg_pixel),
            o(r.candidates_per_visibility_sample),
            o(r.solved_per_visibility_sample),
            o(r.empty_per_visibility_sample),
            o(r.ideal_per_visibility_sample),
            o(r.spans_per_visibility_sample),
            r.aov_seconds,
            o(r.x),
            r.triangles,
            r.accel_build_seconds,
            o(r.rmse_clamped)
        );
    }
    s
}

/// Whether an analytic row has any adaptivity on (the settings string holds
/// `key=value` pairs separated by spaces).
fn is_adaptive(r: &Row) -> bool {
    adaptive_settings(&r.settings)
}

/// A target-error configuration (`render.target_error` set).
fn is_target(r: &Row) -> bool {
    r.settings.split_whitespace().any(|kv| kv.starts_with("target_error="))
}

fn adaptive_settings(settings: &str) -> bool {
    let on = |key: &str| {
        settings.split_whitespace().any(|kv| {
            kv.strip_prefix(key)
                .and_then(|v| v.strip_prefix('='))
                .is_some_and(|v| v != "0")
        })
    };
    on("visibility_adaptive") || on("shading_adaptive") || on("shading_samples_adaptive")
}


/// Error at time `t` on a front, interpolated log-log between the two points
/// that bracket `t`; `None` outside the front's measured time range (no
/// extrapolation).
fn error_at(front: &[(f64, f64)], t: f64) -> Option<f64> {
    if front.len() == 1 && front[0].0 == t {
        return Some(front[0].1);
    }
    for w in front.windows(2) {
        let ((t0, e0), (t1, e1)) = (w[0], w[1]);
        if t >= t0 && t <= t1 {
            let u = (t.ln() - t0.ln()) / (t1.ln() - t0.ln());
            return Some((e0.ln() + u * (e1.ln() - e0.ln())).exp());
        }
    }
    None
}

pub fn write(opts: &BenchOptions, rows: &[Row]) -> Result<()> {
    let dir = opts.out_dir.join("bench");
    write_file(&dir.join("rows.csv"), &csv(rows))?;
    write_file(&dir.join("rows.json"), &(serde_json::to_string_pretty(rows).unwrap_or_default() + "\n"))?;

    let mut md = String::new();
    let _ = writeln!(md, "# staa benchmarks\n");
    let _ = writeln!(md, "Generated by `staa bench` — every number below comes from the run described here; do not edit by hand.\n");
    let _ = writeln!(md, "* Date: {} (UTC); staa {} at commit `{}`.", today(), env!("CARGO_PKG_VERSION"), git_commit());
    let _ = writeln!(md, "* Machine: {}; {} render threads.", machine_description(), opts.threads.map(|t| t.to_string()).unwrap_or_else(|| "all".into()));
    let _ = writeln!(md, "* Command: `{}`", opts.command);
    let _ = writeln!(
        md,
        "* Resolution {}×{}; times are the median of {} renders (tile loop only; scene loading and accelerator builds are excluded and reported apart). The machine is shared: compare ratios within this run.",
        opts.width,
        opts.height,
        opts.repeats
    );
    let _ = writeln!(
        md,
        "* RMSE over R, G, B against a stochastic reference of {} spp (two half-sample renders with different seeds, averaged); the reference's own noise, estimated from their difference, is subtracted in quadrature (raw values in `bench/rows.csv`).\n",
        opts.reference_spp
    );

    let scenes: Vec<String> = {
        let mut v: Vec<String> = rows.iter().map(|r| r.scene.clone()).collect();
        v.dedup();
        let mut seen = Vec::new();
        for s in v {
            if !seen.contains(&s) {
                seen.push(s);
            }
        }
        seen
    };

    // Error against time.
    let err_rows: Vec<&Row> = rows.iter().filter(|r| r.suite == "error").collect();
    if !err_rows.is_empty() {
        let _ = writeln!(md, "## Run time against error\n");
        let _ = writeln!(md, "| scene | target RMSE | stochastic time | analytic time | stochastic / analytic | --target-error time | stochastic / target-error |");
        let _ = writeln!(md, "| --- | --- | --- | --- | --- | --- | --- |");
        let mut details = String::new();
        for scene in &scenes {
            let sr: Vec<&&Row> = err_rows.iter().filter(|r| &r.scene == scene).collect();
            if sr.is_empty() {
                continue;
            }
            let pts = |m: &str| -> Vec<(f64, f64)> { sr.iter().filter(|r| r.method == m && !is_target(r)).filter_map(|r| r.rmse.map(|e| (r.seconds, e))).collect() };
            let sf = pareto(&pts("stochastic"));
            let af = pareto(&pts("analytic"));
            let target_pts: Vec<(f64, f64)> = sr.iter().filter(|r| is_target(r)).filter_map(|r| r.rmse.map(|e| (r.seconds, e))).collect();
            let tf = pareto(&target_pts);
            let ts = time_to_error(&sf, opts.target_rmse);
            let ta = time_to_error(&af, opts.target_rmse);
            let tt = time_to_error(&tf, opts.target_rmse);
            let ratio = |other: Option<f64>, name: &str| match (ts, other) {
                (Some(s), Some(a)) => format!("{:.2}×", s / a),
                (None, Some(_)) => "stochastic never reached it".into(),
                (Some(_), None) => format!("{name} never reached it"),
                _ => "—".into(),
            };
            let _ = writeln!(
                md,
                "| {scene} | {} | {} | {} | {} | {} | {} |",
                opts.target_rmse,
                f(ts, 3),
                f(ta, 3),
                ratio(ta, "analytic"),
                f(tt, 3),
                ratio(tt, "target-error")
            );

            let _ = writeln!(details, "### {scene}\n");
            let _ = writeln!(details, "![{scene}: RMSE against render time](bench/{scene}-error.png)\n");
            let _ = writeln!(details, "| configuration | seconds (min–max) | RMSE | PSNR dB | vis. samples / non-bg px | shading samples / non-bg px | candidates / vis. sample |");
            let _ = writeln!(details, "| --- | --- | --- | --- | --- | --- | --- |");
            for r in &sr {
                let _ = writeln!(
                    details,
                    "| {} | {:.3} ({:.3}–{:.3}) | {} | {} | {} | {} | {} |",
                    r.label,
                    r.seconds,
                    r.seconds_min,
                    r.seconds_max,
                    e(r.rmse),
                    f(r.psnr, 1),
                    f(r.visibility_per_nonbg_pixel, 2),
                    f(r.shading_per_nonbg_pixel, 2),
                    f(r.candidates_per_visibility_sample, 1)
                );
            }
            // Adaptive against non-adaptive analytic settings at equal time.
            let adaptive: Vec<(f64, f64)> = sr.iter().filter(|r| r.method == "analytic" && is_adaptive(r) && !is_target(r)).filter_map(|r| r.rmse.map(|e| (r.seconds, e))).collect();
            let plain = pareto(&sr.iter().filter(|r| r.method == "analytic" && !is_adaptive(r) && !is_target(r)).filter_map(|r| r.rmse.map(|e| (r.seconds, e))).collect::<Vec<_>>());
            let mut cmp = Vec::new();
            let mut ahead = 0;
            for (t, err) in pareto(&adaptive) {
                if let Some(pe) = error_at(&plain, t) {
                    cmp.push(format!(
                        "at {t:.3} s adaptive {err:.2e} vs non-adaptive {pe:.2e} ({:.2}×)",
                        pe / err
                    ));
                    ahead += (pe > err) as usize;
                }
            }
            if !cmp.is_empty() {
                let _ = writeln!(
                    details,
                    "\nAdaptive against non-adaptive analytic settings at equal time: each point of the adaptive Pareto front against the non-adaptive front's error at the same time (interpolated log-log, never extrapolated; ratio > 1: adaptive ahead). Ahead at {ahead} of {}: {}.\n",
                    cmp.len(),
                    cmp.join("; ")
                );
            } else {
                let _ = writeln!(details);
            }
            let mut stoch = pts("stochastic");
            stoch.sort_by(|a, b| a.0.total_cmp(&b.0));
            let series = vec![
                Series { name: "stochastic (spp ladder)".into(), points: stoch },
                Series { name: "analytic, non-adaptive (Pareto front)".into(), points: plain.clone() },
                Series { name: "analytic, adaptive (Pareto front)".into(), points: pareto(&adaptive) },
                Series { name: "analytic, --target-error (Pareto front)".into(), points: tf.clone() },
            ];
            plot::loglog(&opts.out_dir.join("bench").join(format!("{scene}-error.png")), &format!("{scene}: RMSE against render time"), "render seconds", "RMSE", &series)?;
        }
        let _ = writeln!(md, "\nTime to reach the target RMSE, interpolated log-log on each method's Pareto front (analytic: the fixed sample settings; --target-error: the `analytic target E` rows, `render.target_error` as the only setting).\n");
        md.push_str(&details);
    }

    // The ladder.
    let ladder: Vec<&Row> = rows.iter().filter(|r| r.suite == "ladder").collect();
    if !ladder.is_empty() {
        let _ = writeln!(md, "## The paper's Fig. 5 ladder\n");
        let _ = writeln!(md, "The paper reports, on its Fig. 5 scene (our `checker_fall`), 1.87 visibility samples per non-background pixel for (c)–(e) and 19.96 spatial-temporal shading samples per non-background pixel for (e).\n");
        for scene in &scenes {
            let sr: Vec<&&Row> = ladder.iter().filter(|r| &r.scene == scene).collect();
            if sr.is_empty() {
                continue;
            }
            let _ = writeln!(md, "### {scene}\n");
            let _ = writeln!(md, "| configuration | seconds | RMSE | vis. samples / non-bg px | shading samples / non-bg px | paper |");
            let _ = writeln!(md, "| --- | --- | --- | --- | --- | --- |");
            for r in sr {
                let paper = if scene == "checker_fall" {
                    match r.label.get(..3) {
                        Some("(c)") | Some("(d)") => "1.87 vis",
                        Some("(e)") => "1.87 vis, 19.96 shading",
                        _ => "",
                    }
                } else {
                    ""
                };
                let _ = writeln!(
                    md,
                    "| {} | {:.3} | {} | {} | {} | {paper} |",
                    r.label,
                    r.seconds,
                    e(r.rmse),
                    f(r.visibility_per_nonbg_pixel, 2),
                    f(r.shading_per_nonbg_pixel, 2)
                );
            }
            let _ = writeln!(md);
        }
    }

    // Accelerators.
    let acc: Vec<&Row> = rows.iter().filter(|r| r.suite == "accel").collect();
    if !acc.is_empty() {
        let _ = writeln!(md, "## Embree against the pure-Rust BVH (whole renders)\n");
        let _ = writeln!(md, "Analytic images are checked bit-identical between the two before the numbers are written.\n");
        let _ = writeln!(md, "| scene | configuration | triangles | embree s | bvh s | bvh / embree | build embree s | build bvh s |");
        let _ = writeln!(md, "| --- | --- | --- | --- | --- | --- | --- | --- |");
        let mut groups: BTreeMap<(String, String), Vec<&Row>> = BTreeMap::new();
        for r in &acc {
            let base = r.label.split(" (").next().unwrap_or(&r.label).to_string();
            groups.entry((r.scene.clone(), base)).or_default().push(r);
        }
        for ((scene, label), rs) in groups {
            let find = |a: &str| rs.iter().find(|r| r.accel == a);
            let (em, bv) = (find("embree"), find("bvh"));
            let ratio = match (em, bv) {
                (Some(a), Some(b)) => format!("{:.2}", b.seconds / a.seconds),
                _ => "—".into(),
            };
            let tris = rs.first().map(|r| r.triangles).unwrap_or(0);
            let _ = writeln!(
                md,
                "| {scene} | {label} | {tris} | {} | {} | {ratio} | {} | {} |",
                f(em.map(|r| r.seconds), 3),
                f(bv.map(|r| r.seconds), 3),
                f(em.map(|r| r.accel_build_seconds), 3),
                f(bv.map(|r| r.accel_build_seconds), 3)
            );
        }
        let _ = writeln!(md);
    }

    // Scaling.
    let scaling_suites = [
        ("scaling-resolution", "Render time against resolution (checker_fall)", "pixels"),
        ("scaling-triangles", "Render time against triangle count (moving sphere)", "triangles"),
        ("scaling-motion", "Render time against motion length (sphere, 16k triangles)", "motion (radii)"),
        ("scaling-segments", "Render time against motion segments (door_swing)", "segments"),
    ];
    let mut any_scaling = false;
    for (suite, title, xlabel) in scaling_suites {
        let sr: Vec<&Row> = rows.iter().filter(|r| r.suite == suite).collect();
        if sr.is_empty() {
            continue;
        }
        if !any_scaling {
            let _ = writeln!(md, "## Scaling\n");
            any_scaling = true;
        }
        let _ = writeln!(md, "### {title}\n");
        let _ = writeln!(md, "![{title}](bench/{suite}.png)\n");
        let _ = writeln!(md, "| {xlabel} | configuration | seconds | candidates / vis. sample | vis. samples / non-bg px |");
        let _ = writeln!(md, "| --- | --- | --- | --- | --- |");
        for r in &sr {
            let _ = writeln!(
                md,
                "| {} | {} | {:.3} | {} | {} |",
                f(r.x, if suite == "scaling-motion" { 3 } else { 0 }),
                r.label,
                r.seconds,
                f(r.candidates_per_visibility_sample, 1),
                f(r.visibility_per_nonbg_pixel, 2)
            );
        }
        let _ = writeln!(md);
        let mut labels: Vec<String> = sr.iter().map(|r| r.label.clone()).collect();
        labels.sort();
        labels.dedup();
        let series: Vec<Series> = labels
            .iter()
            .map(|l| Series {
                name: l.clone(),
                // A zero x (no motion) cannot sit on a log axis: plotted at the
                // smallest positive value / 2 is misleading, so it is left out.
                points: sr.iter().filter(|r| &r.label == l).filter_map(|r| r.x.filter(|x| *x > 0.0).map(|x| (x, r.seconds))).collect(),
            })
            .collect();
        plot::loglog(&opts.out_dir.join("bench").join(format!("{suite}.png")), title, xlabel, "render seconds", &series)?;
    }

    // The analytic default against stochastic sampling at equal (clamped) error.
    let heavy = default_against_stochastic(rows);
    if !heavy.is_empty() {
        let _ = writeln!(md, "## The analytic default against stochastic sampling (clamped RMSE)\n");
        let _ = writeln!(
            md,
            "Per scene with an `analytic default` row (the heavy suite): the stochastic row of the most samples per pixel up to 64, and whether the analytic default reaches that row's RMSE in less render time. RMSE here is of values clamped to [0, 1], as a viewer shows them (image and reference; the reference's noise removed), so that a few fireflies of a highlight do not decide it. *Analytic to that RMSE*: the render time at which the analytic rows' front (default and fixed settings) reaches it, interpolated log-log.\n"
        );
        let _ = writeln!(md, "| scene | stochastic | its seconds | its RMSE | analytic default seconds | its RMSE | analytic to that RMSE | analytic default ahead |");
        let _ = writeln!(md, "| --- | --- | --- | --- | --- | --- | --- | --- |");
        for h in &heavy {
            let _ = writeln!(
                md,
                "| {} | {} | {:.3} | {} | {:.3} | {} | {} | {} |",
                h.scene,
                h.stochastic.label,
                h.stochastic.seconds,
                e(h.stochastic.rmse_clamped),
                h.analytic.seconds,
                e(h.analytic.rmse_clamped),
                f(h.analytic_to_error, 3),
                if h.ahead { "yes" } else { "no" }
            );
        }
        let _ = writeln!(md);
    }

    // Candidate efficiency.
    let eff: Vec<&Row> = rows.iter().filter(|r| r.suite == "efficiency").collect();
    if !eff.is_empty() {
        let _ = writeln!(md, "## Candidate efficiency of the analytic visibility\n");
        let _ = writeln!(
            md,
            "Default analytic settings, per visibility sample: the (triangle, segment) entries the slab broad phase returns (candidates), those the exact solver then works on (moving solves and static tests), the solves that found no coverage, the entries that really cover the sample at some shutter time (ideal, by an extra exact solve of every candidate), and visible spans. Efficiency = ideal / candidates. Render times of these rows include the extra solve and are not comparable.\n"
        );
        let _ = writeln!(md, "| scene | triangles | candidates | solved | empty solves | ideal | efficiency | visible spans |");
        let _ = writeln!(md, "| --- | --- | --- | --- | --- | --- | --- | --- |");
        for r in &eff {
            let efficiency = match (r.ideal_per_visibility_sample, r.candidates_per_visibility_sample) {
                (Some(i), Some(c)) if c > 0.0 => Some(i / c),
                _ => None,
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                r.scene,
                r.triangles,
                f(r.candidates_per_visibility_sample, 1),
                f(r.solved_per_visibility_sample, 1),
                f(r.empty_per_visibility_sample, 1),
                f(r.ideal_per_visibility_sample, 1),
                f(efficiency, 2),
                f(r.spans_per_visibility_sample, 2)
            );
        }
        let _ = writeln!(md);
    }

    // Shortcuts.
    let sc: Vec<&Row> = rows.iter().filter(|r| r.suite == "shortcuts").collect();
    if !sc.is_empty() {
        let _ = writeln!(md, "## The exact shortcuts, on and off\n");
        let _ = writeln!(
            md,
            "`--no-shortcuts` turns off, all together, the static-geometry ray test, one temporal shading sample for time-constant shading, back-face skipping on closed meshes, the front-to-back occlusion skip and the empty-tile fill. Before these numbers were written the run checked that the images agree (coverage `A` bit for bit, colour within 1e-5: the static and moving solver paths round differently) and that asking for every AOV leaves the colour bit-identical.\n"
        );
        let _ = writeln!(md, "| scene | on s | off s | off / on | solved / vis. sample on | off | all AOVs s | AOV thread-s | AOV thread-s, none asked |");
        let _ = writeln!(md, "| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
        for scene in &scenes {
            let find = |l: &str| sc.iter().find(|r| &r.scene == scene && r.label == l);
            let (Some(on), Some(off), Some(aov)) = (find("shortcuts on"), find("shortcuts off"), find("all AOVs")) else { continue };
            let _ = writeln!(
                md,
                "| {scene} | {:.3} | {:.3} | {:.2} | {} | {} | {:.3} | {:.3} | {:.3} |",
                on.seconds,
                off.seconds,
                off.seconds / on.seconds,
                f(on.solved_per_visibility_sample, 1),
                f(off.solved_per_visibility_sample, 1),
                aov.seconds,
                aov.aov_seconds,
                on.aov_seconds
            );
        }
        let _ = writeln!(md);
        let still = |l: &str| sc.iter().find(|r| r.scene == super::STILL_SCENE && r.label == l);
        if let (Some(a), Some(i)) = (still(super::STILL_ANALYTIC), still(super::STILL_INSTANT)) {
            let _ = writeln!(
                md,
                "A scene where nothing moves (`{}`: a static sphere of 4k triangles before the backdrop): the analytic method with 4 fixed positions per pixel and no adaptivity renders in {:.3} s, an instantaneous render of 4 samples per pixel in {:.3} s: **{:.2}×**.\n",
                super::STILL_SCENE,
                a.seconds,
                i.seconds,
                a.seconds / i.seconds
            );
        }
    }

    let _ = writeln!(md, "## The 4K production stress frame\n");
    let _ = writeln!(md, "Measured apart, by `bash benches/stress.sh --doc docs/STRESS.md`: see [STRESS.md](STRESS.md).\n");

    // Criterion results, when `cargo bench` has been run in this tree.
    let crit = criterion_table(Path::new("target/criterion"));
    if !crit.is_empty() {
        let _ = writeln!(md, "## Kernel benchmarks (criterion)\n");
        let _ = writeln!(md, "From the last `cargo bench` in this tree (`target/criterion/*/new/estimates.json`): median time per iteration and, where the bench declares it, throughput.\n");
        let _ = writeln!(md, "| benchmark | median | throughput |");
        let _ = writeln!(md, "| --- | --- | --- |");
        for (name, median_ns, thr) in crit {
            let t = if median_ns >= 1e6 { format!("{:.2} ms", median_ns / 1e6) } else if median_ns >= 1e3 { format!("{:.2} µs", median_ns / 1e3) } else { format!("{median_ns:.1} ns") };
            let _ = writeln!(md, "| {name} | {t} | {thr} |");
        }
        let _ = writeln!(md);
    }
    write_file(&opts.out_dir.join("BENCHMARKS.md"), &md)
}

/// `(benchmark id, median ns, throughput)` from criterion's output directory.
/// One scene of [`default_against_stochastic`].
struct DefaultAgainstStochastic<'a> {
    scene: String,
    stochastic: &'a Row,
    analytic: &'a Row,
    /// When the analytic rows' clamped-RMSE front reaches the stochastic row's.
    analytic_to_error: Option<f64>,
    /// The analytic default is at or below the stochastic row's clamped RMSE in
    /// less render time.
    ahead: bool,
}

/// For every scene of the error rows with an `analytic default` row: that row
/// against the stochastic row of the most samples per pixel up to 64, on clamped
/// RMSE (issue 11's heavy-suite criterion).
fn default_against_stochastic(rows: &[Row]) -> Vec<DefaultAgainstStochastic<'_>> {
    let mut out = Vec::new();
    let mut scenes: Vec<&str> = Vec::new();
    for r in rows.iter().filter(|r| r.suite == "error" && r.label == "analytic default") {
        if !scenes.contains(&r.scene.as_str()) {
            scenes.push(&r.scene);
        }
    }
    for scene in scenes {
        let of_scene = || rows.iter().filter(move |r| r.suite == "error" && r.scene == scene && r.rmse_clamped.is_some());
        let spp = |r: &Row| r.label.strip_prefix("stochastic ").and_then(|l| l.strip_suffix(" spp")).and_then(|n| n.parse::<u32>().ok());
        let stochastic = of_scene().filter(|r| r.method == "stochastic" && spp(r).is_some_and(|n| n <= 64)).max_by_key(|r| spp(r));
        let analytic = of_scene().find(|r| r.label == "analytic default");
        let (Some(stochastic), Some(analytic)) = (stochastic, analytic) else { continue };
        let target = stochastic.rmse_clamped.unwrap_or(f64::NAN);
        let front = pareto(&of_scene().filter(|r| r.method == "analytic").filter_map(|r| r.rmse_clamped.map(|e| (r.seconds, e))).collect::<Vec<_>>());
        let ahead = analytic.rmse_clamped.is_some_and(|e| e <= target) && analytic.seconds < stochastic.seconds;
        out.push(DefaultAgainstStochastic { scene: scene.to_string(), stochastic, analytic, analytic_to_error: time_to_error(&front, target), ahead });
    }
    out
}

fn criterion_table(root: &Path) -> Vec<(String, f64, String)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for entry in entries.flatten() {
            let p = entry.path();
            if p.is_dir() {
                if p.file_name().is_some_and(|n| n == "new") {
                    let est = std::fs::read_to_string(p.join("estimates.json")).ok().and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
                    let bench = std::fs::read_to_string(p.join("benchmark.json")).ok().and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
                    if let (Some(est), Some(bench)) = (est, bench) {
                        let median = est["median"]["point_estimate"].as_f64().unwrap_or(f64::NAN);
                        let id = bench["full_id"].as_str().unwrap_or("?").to_string();
                        let thr = match (&bench["throughput"]["Elements"], &bench["throughput"]["Bytes"]) {
                            (serde_json::Value::Number(n), _) => {
                                let n = n.as_f64().unwrap_or(0.0);
                                format!("{:.3} M elements/s", n / median * 1e3)
                            }
                            (_, serde_json::Value::Number(n)) => format!("{:.1} MB/s", n.as_f64().unwrap_or(0.0) / median * 1e3),
                            _ => String::new(),
                        };
                        out.push((id, median, thr));
                    }
                } else if p.file_name().is_none_or(|n| n != "report" && n != "base" && n != "change") {
                    stack.push(p);
                }
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

#[cfg(test)]
mod tests {
    use super::{adaptive_settings, default_against_stochastic};
    use crate::bench::Row;

    fn row(scene: &str, label: &str, method: &str, seconds: f64, rmse_clamped: f64) -> Row {
        let (scene, label, method) = (scene.to_string(), label.to_string(), method.to_string());
        Row { suite: "error".into(), scene, label, method, seconds, rmse_clamped: Some(rmse_clamped), ..Row::default() }
    }

    /// The heavy-suite comparison takes the stochastic row of most spp up to 64,
    /// calls the default ahead only when it is both at or below that row's clamped
    /// RMSE and faster, and finds when the analytic front reaches that RMSE.
    #[test]
    fn the_default_is_compared_with_stochastic_64_on_clamped_rmse() {
        let rows = vec![
            row("a", "stochastic 16 spp", "stochastic", 2.0, 0.02),
            row("a", "stochastic 64 spp", "stochastic", 8.0, 0.01),
            row("a", "stochastic 256 spp", "stochastic", 32.0, 0.005),
            row("a", "analytic target 0.02", "analytic", 4.0, 0.016),
            row("a", "analytic default", "analytic", 6.0, 0.008),
            row("b", "stochastic 64 spp", "stochastic", 8.0, 0.01),
            row("b", "analytic default", "analytic", 12.0, 0.004),
            row("c", "stochastic 64 spp", "stochastic", 8.0, 0.01),
        ];
        let h = default_against_stochastic(&rows);
        assert_eq!(h.iter().map(|h| h.scene.as_str()).collect::<Vec<_>>(), ["a", "b"]);
        assert_eq!(h[0].stochastic.label, "stochastic 64 spp");
        assert!(h[0].ahead);
        // Between (4 s, 0.016) and (6 s, 0.008), log-log.
        let t = h[0].analytic_to_error.unwrap();
        assert!(t > 4.0 && t < 6.0, "{t}");
        assert!((t - 4.0 * 1.5f64.powf((0.016f64 / 0.01).ln() / 2f64.ln())).abs() < 1e-9, "{t}");
        // Better but slower is not ahead; its front reaches the RMSE at its one point.
        assert!(!h[1].ahead);
        assert_eq!(h[1].analytic_to_error, Some(12.0));
    }

    #[test]
    fn any_adaptivity_counts_and_zeros_do_not() {
        let plain = "method=analytic visibility_samples=4 shading_samples=8 visibility_adaptive=0 shading_adaptive=0 shading_samples_adaptive=0";
        assert!(!adaptive_settings(plain));
        assert!(adaptive_settings(&plain.replace(
            "shading_samples_adaptive=0",
            "shading_samples_adaptive=64"
        )));
        assert!(adaptive_settings(
            &plain.replace("shading_adaptive=0 ", "shading_adaptive=4 ")
        ));
        assert!(adaptive_settings(
            &plain.replace("visibility_adaptive=0", "visibility_adaptive=8")
        ));
        assert!(!adaptive_settings("method=stochastic spp=16"));
    }
}
