//! Shards read back from files: `StudyResult::check` and `merge` take any JSON, a shard of 0 or 1
//! trials included, and refuse what a study cannot have written with an error, never a panic.

use std::sync::OnceLock;

use foxhunt_core::SensorKind;
use foxhunt_sim::{Case, Shard, SimConfig, Study, StudyKind, StudyResult};
use proptest::prelude::*;
use serde_json::Value;

/// A small cheap study: two cases of the paper's model on a 100 m area.
fn study(trials: u64) -> Study {
    let case = |label: &str, sensor| {
        let mut config = SimConfig::default();
        config.hunt.area_m = 100.0;
        config.hunt.sensor = sensor;
        Case { label: label.into(), config, paper_s: None }
    };
    Study {
        kind: StudyKind::SweepCone,
        seed: 11,
        trials,
        cases: vec![case("fov", SensorKind::Fov), case("ib, with a comma", SensorKind::Ib)],
    }
}

fn run(study: &Study, shard: Option<Shard>) -> StudyResult {
    study.run(shard, &|| {}).unwrap()
}

/// What `--out` writes, read back.
fn round_trip(r: &StudyResult) -> StudyResult {
    serde_json::from_str(&serde_json::to_string_pretty(r).unwrap()).unwrap()
}

/// Shards 1/2 and 2/2 of a 5-trial study, as JSON values.
fn shards() -> &'static (Value, Value) {
    static SHARDS: OnceLock<(Value, Value)> = OnceLock::new();
    SHARDS.get_or_init(|| {
        let s = study(5);
        let value = |k| serde_json::to_value(run(&s, Some(Shard::new(k, 2).unwrap()))).unwrap();
        (value(1), value(2))
    })
}

#[test]
fn shards_of_zero_and_one_trial_read_back_and_merge() {
    // One trial in two shards: one shard of 1 trial (no standard error) and one of 0 (no mean).
    let s = study(1);
    let whole = run(&s, None);
    let one = round_trip(&run(&s, Some(Shard::new(1, 2).unwrap())));
    let none = round_trip(&run(&s, Some(Shard::new(2, 2).unwrap())));
    assert_eq!((one.rows[0].summary.trials, one.rows[0].summary.stderr_s), (1, None));
    assert_eq!((none.rows[0].summary.trials, none.rows[0].summary.mean_s), (0, None));
    assert_eq!(StudyResult::merge(&[none.clone(), one.clone()]).unwrap(), whole);
    // Three trials in three shards of one each.
    let s = study(3);
    let parts: Vec<StudyResult> =
        (1..=3).map(|k| round_trip(&run(&s, Some(Shard::new(k, 3).unwrap())))).collect();
    assert_eq!(StudyResult::merge(&parts).unwrap(), run(&s, None));
    // A merged result is a whole result: it reads back and merges alone.
    let merged = round_trip(&StudyResult::merge(&parts).unwrap());
    assert_eq!(StudyResult::merge(std::slice::from_ref(&merged)).unwrap(), merged);
}

fn mangled(f: impl FnOnce(&mut Value)) -> Result<(), String> {
    let (mut a, b) = shards().clone();
    f(&mut a);
    let a: StudyResult = serde_json::from_value(a).map_err(|e| format!("parse: {e}"))?;
    let b: StudyResult = serde_json::from_value(b).unwrap();
    StudyResult::merge(&[a, b]).map(|_| ()).map_err(|e| e.to_string())
}

#[test]
fn impossible_records_are_refused_by_name() {
    assert_eq!(mangled(|_| {}), Ok(()));
    for (what, edit, expect) in [
        (
            "trial 99",
            Box::new(|v: &mut Value| v["records"][0][0]["trial"] = 99.into()) as Box<dyn Fn(&mut Value)>,
            "trial 99 out of range",
        ),
        (
            "a trial of the other shard",
            Box::new(|v: &mut Value| v["records"][0][0]["trial"] = 1.into()),
            "not in shard 1/2",
        ),
        (
            "a negative time",
            Box::new(|v: &mut Value| v["records"][0][0]["time_s"] = (-3.0).into()),
            "time_s -3",
        ),
        (
            "a time past the cap",
            Box::new(|v: &mut Value| v["records"][1][0]["time_s"] = 1e9.into()),
            "time_s 1000000000",
        ),
        (
            "no observations",
            Box::new(|v: &mut Value| v["records"][0][1]["observations"] = 0.into()),
            "observations 0",
        ),
        (
            "a max-norm of 2",
            Box::new(|v: &mut Value| v["records"][0][0]["max_norm"] = 2.0.into()),
            "max_norm 2",
        ),
        (
            "a negative error",
            Box::new(|v: &mut Value| v["records"][0][0]["error_m"] = (-1.0).into()),
            "error_m -1",
        ),
        (
            "capped but located",
            Box::new(|v: &mut Value| v["records"][0][0]["capped"] = true.into()),
            "capped true",
        ),
        (
            "a trial twice",
            Box::new(|v: &mut Value| {
                let r = v["records"][0][0].clone();
                v["records"][0].as_array_mut().unwrap().push(r);
            }),
            "appears twice",
        ),
        (
            "a trial missing",
            Box::new(|v: &mut Value| {
                v["records"][0].as_array_mut().unwrap().pop();
            }),
            "has 2 trials where its shard has 3",
        ),
        ("more records than trials", Box::new(|v: &mut Value| v["trials"] = 1.into()), "out of range"),
        (
            "a shard 0/0",
            Box::new(|v: &mut Value| v["shard"] = serde_json::json!({"index": 0, "count": 0})),
            "shard",
        ),
        ("zero trials", Box::new(|v: &mut Value| v["trials"] = 0.into()), "trials"),
        ("u64::MAX trials", Box::new(|v: &mut Value| v["trials"] = u64::MAX.into()), "trials"),
        (
            "a row too few",
            Box::new(|v: &mut Value| {
                v["rows"].as_array_mut().unwrap().pop();
            }),
            "1 rows",
        ),
        ("a case renamed", Box::new(|v: &mut Value| v["cases"][0]["label"] = "".into()), "empty name"),
        (
            "two cases of one name",
            Box::new(|v: &mut Value| v["cases"][1]["label"] = "fov".into()),
            "two cases",
        ),
        ("a kind of no study", Box::new(|v: &mut Value| v["kind"] = "sweep".into()), "unknown variant"),
        (
            "a case that cannot run",
            Box::new(|v: &mut Value| v["cases"][0]["config"]["hunt"]["cell_m"] = 7.0.into()),
            "cell-m",
        ),
    ] {
        let err = mangled(edit).expect_err(what);
        assert!(err.contains(expect), "{what}: {err}");
    }
}

/// An arbitrary JSON value, with the numbers that break arithmetic over-represented.
fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        prop_oneof![Just(0u64), Just(1), Just(4), Just(99), Just(u64::MAX)].prop_map(Value::from),
        any::<f64>().prop_filter("JSON has no NaN", |x| x.is_finite()).prop_map(Value::from),
        prop_oneof![Just(-1.0), Just(0.0), Just(0.5), Just(1e300), Just(-1e-300)].prop_map(Value::from),
        "[a-z/ -]{0,10}".prop_map(Value::from),
        prop_oneof![Just("fov"), Just("capped"), Just("located"), Just("table"), Just("sweep-rate")]
            .prop_map(Value::from),
    ];
    leaf.prop_recursive(2, 10, 3, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..3).prop_map(Value::Array),
            proptest::collection::btree_map("[a-z_]{1,6}", inner, 0..3)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// One edit at the place `path` picks (each number chooses a branch, modulo its size): replace the
/// value there, or at the end of the path remove it from its object or duplicate it in its array.
fn mangle(at: &mut Value, path: &[usize], op: u8, with: Value) {
    let Some((&choice, rest)) = path.split_first() else {
        *at = with;
        return;
    };
    match at {
        Value::Array(a) if !a.is_empty() => {
            let i = choice % a.len();
            if op % 4 == 3 && rest.is_empty() {
                let copy = a[i].clone();
                a.push(copy);
            } else {
                mangle(&mut a[i], rest, op, with);
            }
        }
        Value::Object(o) if !o.is_empty() => {
            let key = o.keys().nth(choice % o.len()).cloned().unwrap_or_default();
            if op % 4 == 2 && rest.is_empty() {
                o.remove(&key);
            } else if let Some(next) = o.get_mut(&key) {
                mangle(next, rest, op, with);
            }
        }
        _ => *at = with,
    }
}

/// `default` cases, or `PROPTEST_CASES` for a longer search by hand.
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

proptest! {
    // 256 cases each: a merge checks two shards' configurations, a few milliseconds a case.
    #![proptest_config(ProptestConfig { cases: cases(256), ..ProptestConfig::default() })]

    /// Any text as a shard file: refused or read, then checked and merged without a panic.
    #[test]
    fn any_text_never_panics_merge(text in "(?s).{0,200}") {
        if let Ok(r) = serde_json::from_str::<StudyResult>(&text) {
            let _ = r.check();
            let _ = StudyResult::merge(&[r]);
        }
    }

    /// A real shard with up to four edits anywhere in it: merge refuses it or gives a result that
    /// is itself whole and consistent, never a panic.
    #[test]
    fn mangled_shards_never_panic_merge(
        edits in proptest::collection::vec(
            (proptest::collection::vec(any::<usize>(), 1..7), any::<u8>(), json_value()),
            1..5,
        ),
    ) {
        let (mut a, b) = shards().clone();
        for (path, op, with) in edits {
            mangle(&mut a, &path, op, with);
        }
        let text = serde_json::to_string(&a).unwrap();
        if let Ok(a) = serde_json::from_str::<StudyResult>(&text) {
            let b: StudyResult = serde_json::from_value(b.clone()).unwrap();
            if let Ok(merged) = StudyResult::merge(&[a, b]) {
                prop_assert!(merged.check().is_ok(), "{:?}", merged.check());
                for row in &merged.rows {
                    prop_assert_eq!(row.summary.trials, 5);
                    prop_assert!(row.summary.mean_s.is_some_and(f64::is_finite));
                }
            }
        }
    }
}

#[test]
fn csv_keeps_labels_with_commas_and_quotes_in_one_field() {
    let mut s = study(2);
    s.cases[0].label = "say \"fov\"".into();
    let result = run(&s, None);
    let text = foxhunt_sim::export::result_csv(&result).unwrap();
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    assert_eq!(reader.headers().unwrap().len(), foxhunt_sim::export::RESULT_COLUMNS.len());
    let labels: Vec<String> = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            assert_eq!(r.len(), foxhunt_sim::export::RESULT_COLUMNS.len(), "{r:?}");
            r[0].to_string()
        })
        .collect();
    assert_eq!(labels, ["say \"fov\"", "ib, with a comma"]);
}
