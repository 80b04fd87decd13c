//! The `foxhunt sim` command line: bad options are clear errors naming the option, JSON has the
//! documented shape, and shards merge through the CLI.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn foxhunt(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_foxhunt")).args(args).output().expect("runs the binary")
}

/// Runs `args` and checks it fails with exit code `code` (1: refused by foxhunt, 2: by the
/// argument parser), quickly (before any work), with a message on stderr that names `problem` and
/// is no panic.
fn refused_with(code: i32, args: &[&str], problem: &str) {
    let started = Instant::now();
    let out = foxhunt(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?} should fail with {code}: {err}");
    assert!(err.contains(problem), "{args:?}: the error should name {problem:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(started.elapsed() < Duration::from_secs(20), "{args:?} took {:?}", started.elapsed());
}

fn refused(args: &[&str], problem: &str) {
    refused_with(1, args, problem);
}

#[test]
fn invalid_options_name_the_option() {
    for (args, option) in [
        (vec!["sim", "table", "--cone-width-deg", "200"], "cone-width-deg"),
        (vec!["sim", "table", "--cone-width-deg", "0"], "cone-width-deg"),
        (vec!["sim", "table", "--mistake-rate", "0.5"], "mistake-rate"),
        (vec!["sim", "table", "--area-m=-200"], "area-m"),
        (vec!["sim", "table", "--cell-m", "300"], "cell-m"),
        (vec!["sim", "table", "--rate-hz", "0"], "rate-hz"),
        (vec!["sim", "table", "--yaw-rates-deg-s=-10"], "yaw-rates-deg-s"),
        (vec!["sim", "sweep", "--cone-width-deg", "120,190"], "cone-width-deg"),
        (vec!["sim", "table", "--shard", "9/8"], "shard"),
        (vec!["sim", "compare", "--variant", "bad"], "variant"),
        (vec!["sim", "table", "--approach-nats=-1"], "approach-nats"),
        (vec!["sim", "compare", "--variant", "a=", "--offset-prior-sd-db", "nan"], "offset-prior-sd-db"),
        (vec!["sim", "compare", "--variant", "a=", "--geofence-margin-m=-5"], "geofence-margin-m"),
    ] {
        let out = foxhunt(&args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(option), "{args:?}: error should name {option}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

/// Issue 10's `sim` items, each the binary run with the bad input: exit code 1, a message that
/// names the problem, no panic, no work done first.
#[test]
fn issue_10_bad_inputs_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let file = file.to_str().unwrap();
    let under_file = format!("{file}/out");
    let mut table: Vec<(&str, Vec<&str>, &str)> = vec![
        // 2: thread counts beyond 4 per core, in every command that takes --threads.
        ("2", vec!["sim", "table", "--threads", "5000"], "--threads: expected 1 to"),
        ("2", vec!["sim", "sweep", "--cone-width-deg", "120,180", "--threads", "5000"], "--threads"),
        ("2", vec!["sim", "compare", "--variant", "a=", "--threads", "5000"], "--threads"),
        ("2", vec!["sim", "table", "--threads", "0"], "--threads"),
        // 10: a cap under one period.
        ("10", vec!["sim", "table", "--rate-hz", "1e-9", "--max-time-s", "0.5"], "max-time-s"),
        ("10", vec!["sim", "table", "--rows", "rfb-greedy", "--max-time-s", "10"], "max-time-s"),
        ("10", vec!["sim", "trace", "--rate-hz", "0.01", "--max-time-s", "50"], "max-time-s"),
        ("10", vec!["sim", "table", "--rotation-s", "0"], "rotation-s"),
        // 12: variants that cannot be told apart.
        (
            "12",
            vec!["sim", "compare", "--variant", "a=", "--variant", "a=--hover"],
            "two variants are named \"a\"",
        ),
        ("12", vec!["sim", "compare", "--variant", "=--hover"], "needs a name"),
        ("12", vec!["sim", "compare", "--variant", "  =--hover"], "needs a name"),
        // 17: output folders that cannot be written, before the run.
        ("17", vec!["sim", "table", "--out", "/proc/x"], "--out /proc/x"),
        ("17", vec!["sim", "table", "--out", file], "exists and is not a folder"),
        ("17", vec!["sim", "sweep", "--cone-width-deg", "120,180", "--out", &under_file], "--out"),
        ("17", vec!["sim", "trace", "--out", file], "exists and is not a folder"),
        ("17", vec!["sim", "trace", "--journal", file], "--journal"),
        ("17", vec!["sim", "merge", "--out", file, file], "exists and is not a folder"),
        // 18: a huge area names the area.
        ("18", vec!["sim", "table", "--area-m", "1e30"], "area-m"),
        ("18", vec!["sim", "table", "--area-m", "20000"], "area-m"),
        ("18", vec!["sim", "compare", "--variant", "a=", "--outside-margin-m", "30000"], "outside-margin-m"),
        // Counts that would allocate without end.
        ("-", vec!["sim", "table", "--trials", "0"], "--trials"),
        ("-", vec!["sim", "table", "--trials", "99999999999"], "--trials"),
        // Rows: an enum, named in one place.
        ("review", vec!["sim", "table", "--sensor", "fov", "--planner", "two-step"], "no row of the table"),
        // The world's options that could hang or overflow the target draw.
        ("-", vec!["sim", "table", "--target-outside-m", "1e-300"], "target-outside-m"),
        ("-", vec!["sim", "table", "--target-outside-m", "1e308"], "target-outside-m"),
        ("-", vec!["sim", "table", "--offset-error-db", "1e308"], "offset-error-db"),
    ];
    table.push(("-", vec!["sim", "sweep", "--cone-width-deg", "120,120"], "two cases are named"));
    // Found by running every numeric option at the ends of f64: these panicked (capacity overflow,
    // an overflowing add) building the soft sensor's tables.
    table.push(("-", vec!["sim", "compare", "--variant", "a=", "--soft-sd-db", "1e308"], "soft-sd-db"));
    table.push(("-", vec!["sim", "compare", "--variant", "a=", "--soft-sd-db", "1e-308"], "soft-sd-db"));
    table.push((
        "-",
        vec!["sim", "compare", "--variant", "a=", "--offset-prior-sd-db", "1e6"],
        "offset-prior-sd-db",
    ));
    // Issue 14's world and filter options, each refused by name out of range.
    for (flag, value) in [
        ("--wind-mps", "1000"),
        ("--pose-sd-m", "1e308"),
        ("--target-outside-min-m", "nan"),
        ("--sd-scale-hypotheses", "1,0"),
        ("--sd-scale-weights", "1,2,3"),
        ("--rho-hypotheses", "0,1"),
        ("--mistake-rate-hypotheses", "0.5"),
        ("--outlier-fraction", "0.9"),
        ("--assumed-pose-sd-m", "nan"),
        ("--directions", "100000000000"),
    ] {
        table.push(("14", vec!["sim", "compare", "--variant", "a=", flag, value], &flag[2..]));
    }
    // Issue 15's walking transmitter and its filter, likewise.
    for (flag, value) in [
        ("--target-speed-mps", "1e9"),
        ("--target-speed-mps", "nan"),
        ("--success-radius-m", "0"),
        ("--motion-sd-mps", "nan"),
        ("--motion-sd-mps", "1e308"),
        ("--duty", "0"),
        ("--duty", "1.5"),
        ("--burst-s", "nan"),
        ("--ref-snr-db", "inf"),
        ("--path-loss-exponent", "9"),
        ("--shadow-sd-db", "25"),
        ("--assumed-range-m", "0"),
        ("--assumed-range-m", "nan"),
        ("--assumed-range-scales", "0.5,0"),
        ("--assumed-duty", "0"),
        ("--assumed-path-loss-exponent", "0.5"),
        ("--assumed-shadow-sd-db", "nan"),
        ("--targets", "3"),
        ("--second-power-db", "inf"),
        ("--target-separation-m", "nan"),
        ("--carrier-spacing-hz", "nan"),
        ("--second-source-threshold", "nan"),
        ("--second-source-look-s", "0"),
        ("--second-power-hypotheses-db", "0,40"),
    ] {
        table.push(("15", vec!["sim", "compare", "--variant", "a=", flag, value], &flag[2..]));
    }
    for (item, args, problem) in &table {
        eprintln!("item {item}: {args:?}");
        refused(args, problem);
    }
    // Rows are parsed as the enum: the argument parser refuses a name it does not know.
    refused_with(2, &["sim", "table", "--rows", "fov-greedy,fov-bad"], "expected one of fov-greedy");
    // Nothing was made where the output was refused.
    assert!(!Path::new(&under_file).exists());
}

/// An edit of a shard's JSON.
type Edit = Box<dyn Fn(&mut serde_json::Value)>;

/// A study's JSON written to `dir` by `args` plus `--out dir`, read as a value.
fn shard(args: &[&str], dir: &Path, stem: &str) -> serde_json::Value {
    let mut all = args.to_vec();
    all.extend(["--out", dir.to_str().unwrap()]);
    let out = foxhunt(&all);
    assert!(out.status.success(), "{all:?}: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(dir.join(format!("{stem}.json"))).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Issue 10 item 5: a shard of one trial (no standard error) and one of none (no mean) are what
/// `--shard` writes for a one-trial study in two shards; merge reads them back.
#[test]
fn shards_of_zero_and_one_trial_merge() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let common = ["sim", "table", "--rows", "fov-greedy,ib-greedy", "--trials", "1", "--seed", "5"];
    let mut args = common.to_vec();
    args.extend(["--shard", "1/2"]);
    let one = shard(&args, d, "table-shard1of2");
    assert!(one["rows"][0]["stderr_s"].is_null() && one["rows"][0]["trials"] == 1, "{}", one["rows"][0]);
    args[9] = "2/2";
    let none = shard(&args, d, "table-shard2of2");
    assert!(none["rows"][0]["mean_s"].is_null() && none["rows"][0]["trials"] == 0, "{}", none["rows"][0]);
    let merged = foxhunt(&[
        "sim",
        "merge",
        "--format",
        "json",
        d.join("table-shard2of2.json").to_str().unwrap(),
        d.join("table-shard1of2.json").to_str().unwrap(),
    ]);
    assert!(merged.status.success(), "{}", String::from_utf8_lossy(&merged.stderr));
    let mut whole_args = common.to_vec();
    whole_args.extend(["--format", "json"]);
    let whole = foxhunt(&whole_args);
    let a: serde_json::Value = serde_json::from_slice(&whole.stdout).unwrap();
    let b: serde_json::Value = serde_json::from_slice(&merged.stdout).unwrap();
    assert_eq!(a["rows"], b["rows"]);
    assert_eq!(b["rows"][0]["trials"], 1);
}

/// Issue 10 item 19, and the review's sweep kind: a shard edited into something no study writes
/// is refused naming the file and the problem; a sweep-cone merge writes sweep-cone files that
/// read back.
#[test]
fn merge_refuses_impossible_shards_by_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let common = ["sim", "sweep", "--cone-width-deg", "120,180", "--trials", "4", "--seed", "2"];
    for k in ["1/2", "2/2"] {
        let mut args = common.to_vec();
        args.extend(["--shard", k]);
        shard(&args, d, &format!("sweep-cone-shard{}of2", &k[..1]));
    }
    let good = d.join("sweep-cone-shard1of2.json");
    let other = d.join("sweep-cone-shard2of2.json");
    let value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&good).unwrap()).unwrap();
    let bad = d.join("edited.json");
    let edits: Vec<(&str, Edit, &str)> = vec![
        ("trial 99", Box::new(|v| v["records"][0][0]["trial"] = 99.into()), "trial 99 out of range"),
        ("negative time", Box::new(|v| v["records"][0][0]["time_s"] = (-5.0).into()), "time_s -5"),
        ("huge time", Box::new(|v| v["records"][1][1]["time_s"] = 1e300.into()), "time_s"),
        ("no observations", Box::new(|v| v["records"][0][0]["observations"] = 0.into()), "observations 0"),
        ("trials beyond u64", Box::new(|v| v["trials"] = u64::MAX.into()), "trials"),
        ("fewer trials than records", Box::new(|v| v["trials"] = 1.into()), "out of range"),
        ("a shard 0/0", Box::new(|v| v["shard"] = serde_json::json!({"index": 0, "count": 0})), "shard"),
        ("a kind of no study", Box::new(|v| v["kind"] = "sweep".into()), "unknown variant"),
        ("a null time", Box::new(|v| v["records"][0][0]["time_s"] = serde_json::Value::Null), "expected f64"),
    ];
    for (what, edit, problem) in &edits {
        let mut v = value.clone();
        edit(&mut v);
        std::fs::write(&bad, serde_json::to_string(&v).unwrap()).unwrap();
        eprintln!("{what}");
        refused(&["sim", "merge", bad.to_str().unwrap(), other.to_str().unwrap()], problem);
        refused(&["sim", "merge", bad.to_str().unwrap(), other.to_str().unwrap()], "edited.json");
    }
    std::fs::write(&bad, "{\"kind\": ").unwrap();
    refused(&["sim", "merge", bad.to_str().unwrap()], "edited.json: not a foxhunt sim result");
    // The real shards merge, and what merge writes is named after the study's kind and reads back.
    let merged_dir = d.join("merged");
    let out = foxhunt(&[
        "sim",
        "merge",
        "--out",
        merged_dir.to_str().unwrap(),
        good.to_str().unwrap(),
        other.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for ext in ["json", "csv", "png"] {
        assert!(merged_dir.join(format!("sweep-cone.{ext}")).exists(), "sweep-cone.{ext}");
    }
    let again = foxhunt(&["sim", "merge", merged_dir.join("sweep-cone.json").to_str().unwrap()]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
}

/// The review: a variant name with a comma stays one CSV field.
#[test]
fn compare_csv_quotes_a_name_with_a_comma() {
    let out = foxhunt(&[
        "sim",
        "compare",
        "--preset",
        "paper",
        "--trials",
        "2",
        "--format",
        "csv",
        "--variant",
        "a,b=",
        "--variant",
        "c=--hover",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert!(
        lines[1].starts_with("\"a,b\",soft,greedy,") || lines[1].starts_with("\"a,b\",fov,greedy,"),
        "{text}"
    );
    assert!(lines[2].starts_with("c,"), "{text}");
}

/// Issue 10 item 20: a WARN written to a pipe carries no colour codes.
#[test]
fn warnings_in_a_pipe_have_no_colour_codes() {
    let dir = tempfile::tempdir().unwrap();
    let journals = dir.path().join("j");
    let out = foxhunt(&[
        "sim",
        "trace",
        "--out",
        dir.path().join("t").to_str().unwrap(),
        "--journal",
        journals.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // A journal cut mid-line reads up to its last whole record, with a warning.
    let journal = journals.join("fov/journal.jsonl");
    let bytes = std::fs::read(&journal).unwrap();
    std::fs::write(&journal, &bytes[..bytes.len() - 20]).unwrap();
    let out = foxhunt(&["analyze", journals.join("fov").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("WARN") && err.contains("cut short"), "{err}");
    assert!(!err.contains('\u{1b}'), "colour codes in a pipe: {err:?}");
}

#[test]
fn table_json_has_the_documented_shape() {
    let out =
        foxhunt(&["sim", "table", "--preset", "paper", "--trials", "4", "--seed", "3", "--format", "json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["seed"], 3);
    assert_eq!(v["trials"], 4);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 5);
    let pairs: Vec<(String, String)> = rows
        .iter()
        .map(|r| (r["sensor"].as_str().unwrap().into(), r["policy"].as_str().unwrap().into()))
        .collect();
    assert!(
        pairs.contains(&("fov".into(), "greedy".into())) && pairs.contains(&("rfb".into(), "greedy".into()))
    );
    for r in rows {
        for key in
            ["mean_s", "stderr_s", "median_s", "p95_s", "capped", "trials", "hit_rate", "cred95_coverage"]
        {
            assert!(!r[key].is_null(), "row lacks {key}: {r}");
        }
    }
}

#[test]
fn compare_json_pairs_variants() {
    let out = foxhunt(&[
        "sim",
        "compare",
        "--preset",
        "paper",
        "--trials",
        "6",
        "--format",
        "json",
        "--variant",
        "paper=",
        "--variant",
        "yaw30=--yaw-rates-deg-s 0,10,30",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let variants = v["variants"].as_array().unwrap();
    assert_eq!(variants[0]["name"], "paper");
    assert_eq!(variants[0]["diff_s"], 0.0);
    assert_eq!(variants[1]["name"], "yaw30");
    for key in [
        "mean_s",
        "stderr_s",
        "diff_s",
        "diff_stderr_s",
        "hit_rate",
        "mean_max_norm",
        "cred95_coverage",
        "mean_error_m",
        "trials",
    ] {
        assert!(!variants[1][key].is_null(), "variant lacks {key}");
    }
}

#[test]
fn shards_merge_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let common = [
        "sim",
        "sweep",
        "--preset",
        "paper",
        "--cone-width-deg",
        "120,180",
        "--trials",
        "6",
        "--seed",
        "4",
        "--format",
        "json",
    ];
    let whole = foxhunt(&common);
    assert!(whole.status.success());
    for k in ["1/2", "2/2"] {
        let mut args = common.to_vec();
        args.extend(["--shard", k, "--out", d]);
        assert!(foxhunt(&args).status.success());
    }
    let merged = foxhunt(&[
        "sim",
        "merge",
        "--format",
        "json",
        &format!("{d}/sweep-cone-shard1of2.json"),
        &format!("{d}/sweep-cone-shard2of2.json"),
    ]);
    assert!(merged.status.success(), "{}", String::from_utf8_lossy(&merged.stderr));
    let a: serde_json::Value = serde_json::from_slice(&whole.stdout).unwrap();
    let b: serde_json::Value = serde_json::from_slice(&merged.stdout).unwrap();
    assert_eq!(a["rows"], b["rows"]);
    // One shard alone is refused.
    let partial = foxhunt(&["sim", "merge", &format!("{d}/sweep-cone-shard1of2.json")]);
    assert!(!partial.status.success());
}
