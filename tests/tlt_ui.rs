//! TLT and optimizer fixtures: `tests/ui/tlt/*.isl` (lowering) and `tests/ui/opt/*.isl` (the
//! passes named on the first line, `// passes: a, b` or `// passes: default`), snapshotted as
//! SOURCE, DIAGNOSTICS, then the TLT after lowering and after each pass. The validator runs
//! after lowering and after every pass. `ok_*` fixtures must have no errors, `err_*` at
//! least one (asserted before snapshotting). Plus end-to-end checks of the paper's scenario.

use islc::check::{FsLoader, check_source};
use islc::diagnostic::{Diagnostics, render};
use islc::opt::{self, PIPELINES, PassManager, Plan};
use islc::source::SourceMap;
use islc::tlt::{self, Approx, NodeKind, print};
use std::path::Path;

fn load(path: &Path) -> (SourceMap, Option<islc::check::hir::Hir>, Diagnostics) {
    let text = std::fs::read_to_string(path).expect("fixture is readable");
    let mut map = SourceMap::new();
    let root = env!("CARGO_MANIFEST_DIR");
    let name = path.strip_prefix(root).unwrap_or(path).display().to_string();
    let id = map.add(name, text, false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    (map, hir, diags)
}

/// The passes a fixture's first line names (a pipeline name expands to its passes).
fn passes_of(source: &str) -> Vec<String> {
    let Some(list) = source.lines().next().and_then(|l| l.strip_prefix("// passes:")) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        match PIPELINES.iter().find(|p| p.0 == name) {
            Some((_, ps)) => out.extend(ps.iter().map(|s| s.to_string())),
            None => out.push(name.to_string()),
        }
    }
    out
}

fn fixture(path: &Path, stage_dir: &str) -> String {
    let (map, hir, mut diags) = load(path);
    let source = map.get(islc::source::SourceId(0)).text.clone();
    let passes = passes_of(&source);
    if stage_dir == "opt" {
        assert!(!passes.is_empty(), "{}: opt fixtures name their passes on the first line", path.display());
    }
    let mut trees = Vec::new();
    if let Some(hir) = &hir {
        let (lowered, lower_diags) = tlt::lower(hir);
        diags.extend(lower_diags.sorted());
        tlt::validate(&lowered)
            .unwrap_or_else(|v| panic!("{}: invalid after lowering: {v:?}", path.display()));
        trees.push(("lowering".to_string(), print::text(&lowered, Some(&map), None)));
        let mut t = lowered;
        if !diags.has_errors() {
            let names: Vec<&str> = passes.iter().map(String::as_str).collect();
            let pm = PassManager::from_names(&names).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            for p in pm.passes() {
                p.run(&mut t, &mut diags);
                tlt::validate(&t)
                    .unwrap_or_else(|v| panic!("{}: invalid after {}: {v:?}", path.display(), p.name));
                trees.push((p.name.to_string(), print::text(&t, Some(&map), None)));
            }
            opt::lint_tree(&t, passes.is_empty(), &mut diags);
        }
    }
    let file = path.file_name().and_then(|f| f.to_str()).unwrap_or_default();
    let sorted = diags.sorted();
    let errors = sorted.iter().filter(|d| d.is_error()).count();
    if file.starts_with("ok_") {
        assert_eq!(errors, 0, "{file} must have no errors:\n{}", render::human(&map, &sorted, false));
    } else if file.starts_with("err_") {
        assert!(errors > 0, "{file} must have an error");
    }
    let mut out =
        format!("----- SOURCE\n{source}\n----- DIAGNOSTICS\n{}", render::human(&map, &sorted, false));
    for (after, text) in trees {
        out.push_str(&format!("\n----- TLT after {after}\n{text}"));
    }
    out
}

#[test]
fn tlt_fixtures() {
    insta::glob!("ui/tlt/*.isl", |path| {
        insta::assert_snapshot!(fixture(path, "tlt"));
    });
}

#[test]
fn opt_fixtures() {
    insta::glob!("ui/opt/*.isl", |path| {
        insta::assert_snapshot!(fixture(path, "opt"));
    });
}

#[test]
fn every_pass_has_a_fixture() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ui/opt");
    let mut named = std::collections::BTreeSet::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let text = std::fs::read_to_string(e.unwrap().path()).unwrap();
        named.extend(passes_of(&text));
    }
    for p in opt::registry() {
        assert!(named.contains(p.name), "no fixture under tests/ui/opt runs `{}`", p.name);
    }
}

fn example(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join(name)
}

#[test]
fn paper_scenario_is_one_exact_tube_per_vehicle() {
    let (map, hir, diags) = load(&example("t_intersection.isl"));
    let hir = hir.unwrap_or_else(|| panic!("{}", render::human(&map, &diags.sorted(), false)));
    let a = opt::analyze(&hir, "default").unwrap();
    assert!(a.diagnostics.is_empty(), "{}", render::human(&map, &a.diagnostics.clone().sorted(), false));
    tlt::validate(&a.optimized).unwrap();
    // Lowered: over-approximate at the conjunction of each vehicle; with `□¬conflict` (an
    // over-approximated danger set, so an under-approximated constraint) no guarantee at all.
    for (i, v) in a.lowered.vehicles.iter().enumerate() {
        let sat = a.lowered.node(v.satisfaction);
        assert!(matches!(sat.kind, NodeKind::Intersection { .. }));
        assert_eq!(sat.approx, if i == 0 { Approx::Over } else { Approx::None }, "{}", v.name);
    }
    let plan: &Plan = &a.plan;
    let names: Vec<&str> = plan.vehicles.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["V1", "V2", "V3"]);
    // Optimized: one tube each, exact for V1 and under for the vehicles that avoid danger sets
    // (a feasible verdict is sound).
    for v in &plan.vehicles {
        let want = if v.priority == 1 { Approx::Exact } else { Approx::Under };
        assert_eq!(v.approx, want, "{}", v.name);
        let off = v.tube.offline.as_ref().unwrap_or_else(|| panic!("{} has no offline segment", v.name));
        assert!(off.shared_with.is_empty(), "{}: offline shared with {:?}", v.name, off.shared_with);
        assert!(matches!(a.optimized.kind(off.node), NodeKind::Reach { .. }));
        assert!(!a.optimized.contains_danger(off.node));
    }
    let v1 = plan.vehicle("V1").unwrap();
    assert_eq!(v1.tube.kind, "reach");
    assert!(v1.tube.online.is_none(), "V1 has no online segment");
    assert_eq!(plan.vehicle("V2").unwrap().tube.online.as_ref().unwrap().danger_from, ["V1"]);
    assert_eq!(plan.vehicle("V3").unwrap().tube.online.as_ref().unwrap().danger_from, ["V1", "V2"]);
}

#[test]
fn goal_that_is_not_the_exit_stays_exact_via_rci() {
    let (map, hir, diags) = load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/ui/opt/ok_reach_avoid_goal_not_exit.isl"
    )));
    let hir = hir.unwrap_or_else(|| panic!("{}", render::human(&map, &diags.sorted(), false)));
    let a = opt::analyze(&hir, "default").unwrap();
    assert!(!a.diagnostics.has_errors());
    assert!(!a.diagnostics.iter().any(|d| d.code.as_str().starts_with("W03")));
    let t = &a.optimized;
    let sat = t.node(t.vehicles[0].satisfaction);
    assert_eq!(sat.approx, Approx::Exact);
    let NodeKind::Reach { target, .. } = sat.kind else { panic!("not one tube: {:?}", sat.kind) };
    let NodeKind::Intersection { of } = t.kind(target) else { panic!("target is not g ∧ RCI(c)") };
    assert!(of.iter().any(|c| matches!(t.kind(*c), NodeKind::Rci { .. })));
}

#[test]
fn cli_tlt_json_lists_one_exact_tube_per_vehicle() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_islc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["tlt", "examples/t_intersection.isl", "--stage", "optimized", "--format", "json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let vs = doc["plan"]["vehicles"].as_array().unwrap();
    assert_eq!(vs.len(), 3);
    for (v, online) in vs.iter().zip([None, Some(vec!["V1"]), Some(vec!["V1", "V2"])]) {
        assert_eq!(v["tube"]["approx"], if online.is_none() { "exact" } else { "under" });
        assert_eq!(v["tube"]["offline"]["hash"].as_str().unwrap().len(), 64);
        match online {
            None => assert!(v["tube"]["online"].is_null()),
            Some(from) => assert_eq!(v["tube"]["online"]["danger_from"], serde_json::json!(from)),
        }
    }
    // --stage lowered: the conjunction is over-approximate.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_islc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["tlt", "examples/t_intersection.isl", "--stage", "lowered", "--vehicle", "V2"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("satisfaction = ") && text.contains("[over, varying]"), "{text}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("W0301"));
    assert!(!text.contains("vehicle V1"));
}

#[test]
fn cli_check_warns_about_an_over_approximated_vehicle() {
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_islc"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["check", "tests/ui/opt/ok_two_goals.isl", "--color", "never"])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = run(&[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("W0301") && err.contains("satisfaction set of vehicle `A` is over-approximated"),
        "{err}"
    );
    assert_eq!(run(&["--deny-warnings"]).status.code(), Some(1));
    // The paper's scenario optimizes to exact tubes: no W03xx.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_islc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["check", "examples/t_intersection.isl", "--format", "short"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(!String::from_utf8_lossy(&out.stdout).contains("W03"));
}
