//! Unit tests of the checker on the reference scenario and small inputs.

use super::*;
use crate::model::SetExpr;
use hir::{FormulaKind, VehicleId};
use std::f64::consts::PI;

fn check_text(text: &str) -> (Option<Hir>, Vec<Diagnostic>) {
    let mut map = SourceMap::new();
    let id = map.add("test.isl", text, false);
    let (hir, diags) = check_source(&mut map, id, &NoLoader);
    (hir, diags.sorted())
}

fn reference() -> Hir {
    let (hir, diags) = check_text(include_str!("../../examples/t_intersection.isl"));
    assert!(diags.is_empty(), "{diags:#?}");
    hir.expect("the reference example checks")
}

fn set<'h>(hir: &'h Hir, name: &str) -> &'h SetDef {
    hir.sets.iter().find(|s| s.name == name).unwrap_or_else(|| panic!("no set {name}"))
}

#[test]
fn reference_grid_time_and_model() {
    let hir = reference();
    assert_eq!(hir.models.len(), 1, "three vehicles share one model instance");
    let m = &hir.models[0];
    assert_eq!(m.grid.num_nodes(), 2_293_907);
    assert_eq!(m.grid.shape(), vec![31, 31, 31, 7, 11]);
    assert!(m.grid.axes[2].periodic && !m.grid.axes[0].periodic);
    assert!((m.grid.axes[2].lo + PI).abs() < 1e-15 && (m.grid.axes[2].hi - PI).abs() < 1e-15);
    assert!((m.grid.axes[3].hi - PI / 5.0).abs() < 1e-15);
    assert_eq!(hir.time.num_samples(), 51);
    assert!((hir.clearance - 0.1).abs() < 1e-15);
    assert_eq!(m.model.params[0], ("wheelbase".to_string(), 0.32));
    let names: Vec<&str> = m.model.inputs.iter().map(|u| u.name.as_str()).collect();
    assert_eq!(names, ["s", "a"]);
    assert!((m.model.inputs[0].hi - PI).abs() < 1e-15 && (m.model.inputs[0].lo + PI).abs() < 1e-15);
    assert!((m.model.inputs[1].hi - 0.5).abs() < 1e-15);
    assert_eq!(m.model.position, Some([0, 1]));
    // theta' = v / wheelbase * tan(delta): at v = 1, delta = pi/4 it is 1/0.32.
    let z = [0.0, 0.0, 0.0, PI / 4.0, 1.0];
    assert!((m.model.dynamics.f[2].eval(&z) - 1.0 / 0.32).abs() < 1e-12);
    assert!((m.model.dynamics.f[0].eval(&[0.0, 0.0, PI / 3.0, 0.0, 2.0]) - 1.0).abs() < 1e-12);
    // delta' = s, v' = a: G is the selection of the inputs.
    assert_eq!(m.model.dynamics.g[3][0], crate::model::Expr::Const(1.0));
    assert_eq!(m.model.dynamics.g[4][1], crate::model::Expr::Const(1.0));
    assert_eq!(m.model.dynamics.g[0][0], crate::model::Expr::Const(0.0));
}

#[test]
fn reference_vehicles_priority_and_sets() {
    let hir = reference();
    let v1 = hir.vehicle_by_name("V1").unwrap();
    let v3 = hir.vehicle_by_name("V3").unwrap();
    assert!(hir.higher_than(v1).is_empty());
    assert_eq!(hir.higher_than(v3).len(), 2);
    let veh = hir.vehicle(v1);
    assert_eq!(hir.set(veh.exit).name, "exit2");
    assert_eq!(hir.set(veh.entry).name, "entry3");
    assert_eq!(veh.departure, hir::Window::WithinEarliest { width: 2.2, min_samples: 5 });
    // V1 has nobody above it: its conflict atom is `false`; V3's names V1 and V2.
    let FormulaKind::And(xs) = &hir.vehicle(v3).spec.kind else { panic!("spec is a conjunction") };
    assert_eq!(xs.len(), 3);
    let FormulaKind::Always(inner, None) = &xs[2].kind else { panic!("third conjunct is always") };
    let FormulaKind::Not(c) = &inner.kind else { panic!("always not") };
    let FormulaKind::Conflict(ids) = &c.kind else { panic!("conflict") };
    assert_eq!(ids, &vec![VehicleId(0), VehicleId(1)]);

    let crossing = &set(&hir, "crossing").expr;
    let per = |i: usize| if i == 2 { Some(2.0 * PI) } else { None };
    assert!(crossing.contains(&[0.0, 0.5, 1.0, 0.0, 0.7], &per));
    assert!(!crossing.contains(&[0.0, 0.5, 1.0, 0.0, 0.69], &per));
    assert!(!crossing.contains(&[0.0, 1.2, 1.0, 0.0, 0.9], &per));

    // The west heading wraps through the seam at ±pi.
    let west = hir.sets.iter().find(|s| s.name == "east_arm_westbound").unwrap();
    let SetExpr::Intersection(parts) = &west.expr else { panic!("{:?}", west.expr) };
    let wrap = parts.iter().find_map(|p| match p {
        SetExpr::AngleInterval { lo, hi, .. } => Some((*lo, *hi)),
        _ => None,
    });
    let (lo, hi) = wrap.expect("an angle interval");
    assert!((lo - 0.8 * PI).abs() < 1e-12 && (hi + 0.8 * PI).abs() < 1e-12, "{lo} {hi}");
    assert!(west.expr.contains(&[0.5, 0.8, PI - 0.1, 0.0, 0.5], &per));
    assert!(west.expr.contains(&[0.5, 0.8, -PI + 0.1, 0.0, 0.5], &per));
    assert!(!west.expr.contains(&[0.5, 0.8, 0.0, 0.0, 0.5], &per));

    let exit2 = &set(&hir, "exit2").expr;
    assert_eq!(exit2, &SetExpr::Box { axes: vec![0, 1], lo: vec![-0.4, -1.0], hi: vec![-0.1, -0.7] });
}

#[test]
fn units_are_converted() {
    let src = "use std::models::single_integrator;\n\
               grid single_integrator { x: [-1, 1] m / 11; y: [-100, 100] cm / 11; }\n\
               horizon 2 s every 500 ms;\n\
               set near = (x, y) in ball((0, 0) m, 50 cm);\n\
               set slow = x <= 0.001 km;\n\
               vehicle A: single_integrator(max_speed = 36 km/h) {\n\
                 entry near; exit slow; spec eventually slow;\n\
               }\n";
    let (hir, diags) = check_text(src);
    assert!(diags.iter().all(|d| !d.is_error()), "{diags:#?}");
    let hir = hir.unwrap();
    assert_eq!(hir.time.num_samples(), 5);
    assert!((hir.models[0].model.inputs[0].hi - 10.0).abs() < 1e-12);
    assert!((hir.models[0].grid.axes[1].lo + 1.0).abs() < 1e-12);
    assert_eq!(
        set(&hir, "near").expr,
        SetExpr::Ball { axes: vec![0, 1], center: vec![0.0, 0.0], radius: 0.5 }
    );
}

#[test]
fn nonaffine_dynamics_name_the_term() {
    let src = "model m() { state x: length; input a: speed in [-1, 1] m/s; x' = a * a / (1 m/s); }";
    let (hir, diags) = check_text(src);
    assert!(hir.is_none());
    let d = diags.iter().find(|d| d.code == Code::E0205).expect("E0205");
    let p = d.primary.as_ref().unwrap();
    assert_eq!(&src[p.span.range()], "a * a");
}

/// The JSON of a value with every `span` removed.
fn without_spans(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => serde_json::Value::Object(
            m.into_iter().filter(|(k, _)| k != "span").map(|(k, v)| (k, without_spans(v))).collect(),
        ),
        serde_json::Value::Array(xs) => serde_json::Value::Array(xs.into_iter().map(without_spans).collect()),
        v => v,
    }
}

#[test]
fn unicode_spelling_of_the_reference_gives_the_same_hir() {
    let ascii = include_str!("../../examples/t_intersection.isl");
    let mut uni = String::new();
    for line in ascii.lines() {
        let l = if line.trim_start().starts_with("//") {
            line.to_string()
        } else {
            line.replace("eventually ", "◇ ")
                .replace("always not ", "□ ¬")
                .replace("always ", "□ ")
                .replace(" and ", " ∧ ")
                .replace(" or ", " ∨ ")
        };
        uni.push_str(&l);
        uni.push('\n');
    }
    assert_ne!(ascii, uni);
    let (a, da) = check_text(ascii);
    let (u, du) = check_text(&uni);
    assert!(da.is_empty() && du.is_empty(), "{du:#?}");
    let strip = |h: Hir| {
        let mut v = without_spans(serde_json::to_value(h).unwrap());
        // Set names are the source text, which differs in spelling.
        if let Some(sets) = v.get_mut("sets").and_then(|s| s.as_array_mut()) {
            for s in sets {
                s.as_object_mut().unwrap().remove("name");
            }
        }
        v
    };
    assert_eq!(strip(a.unwrap()), strip(u.unwrap()));
}

#[test]
fn library_files_check_without_vehicles() {
    let (hir, diags) = check_text("use std::models::dubins3d;\nset east = theta in [-30 deg, 30 deg];\n");
    assert!(diags.is_empty(), "{diags:#?}");
    let hir = hir.unwrap();
    assert!(hir.vehicles.is_empty() && hir.priority.is_empty() && hir.models.is_empty());
}

#[test]
fn errors_are_all_reported_and_sorted() {
    let src = "use std::models::single_integrator;\n\
               grid single_integrator { x: [-2, 2] m / 21; y: [2, -2] m / 21; }\n\
               horizon 4 s every 0.3 s;\n\
               set a = x <= 3 s;\n\
               set b = zz >= 1 m;\n";
    let (hir, diags) = check_text(src);
    assert!(hir.is_none());
    let codes: Vec<&str> = diags.iter().map(|d| d.code.as_str()).collect();
    assert_eq!(codes, ["E0212", "E0211", "E0203", "E0201"]);
    let starts: Vec<u32> = diags.iter().map(|d| d.primary.as_ref().unwrap().span.start).collect();
    assert!(starts.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn models_and_sets_bind_arguments_with_the_same_checks() {
    let src = "use std::models::single_integrator;\n\
               grid single_integrator { x: [-1, 1] m / 11; y: [-1, 1] m / 11; }\n\
               horizon 2 s every 500 ms;\n\
               set strip(lo: length, hi: length) = x in [lo, hi];\n\
               set a = strip(0 m, lo = 0.5 m);\n\
               set b = strip(0 m, 1 m, 2 m);\n\
               set c = strip(0 m, hgh = 1 m);\n\
               vehicle A: single_integrator(max_speed = 1 m/s, max_speed = 2 m/s) {\n\
                 entry a; exit b; spec eventually c;\n\
               }\n";
    let (hir, diags) = check_text(src);
    assert!(hir.is_none());
    let msgs: Vec<&str> =
        diags.iter().filter(|d| d.code == Code::E0207).map(|d| d.message.as_str()).collect();
    assert!(msgs.contains(&"parameter `lo` is given twice"), "{msgs:#?}");
    assert!(msgs.contains(&"parameter `max_speed` is given twice"), "{msgs:#?}");
    assert!(msgs.contains(&"set `strip` takes 2 arguments, but 3 were given"), "{msgs:#?}");
    let unknown = diags.iter().find(|d| d.message == "set `strip` has no parameter `hgh`").expect("unknown");
    // Either a did-you-mean or the list of parameters, never nothing.
    assert!(unknown.help.iter().chain(&unknown.notes).any(|t| t.contains("hi")), "{unknown:#?}");
}
