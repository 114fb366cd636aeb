//! Batch runs: several files verified by one command, split into shards that any scheduler can
//! fan out (a CI matrix, a Kubernetes Indexed Job, a Slurm array), and one summary per shard
//! that merges into the batch's.
//!
//! - [`Shard`] is `--shard I/N`, or `--shard auto` read from the scheduler's environment
//!   ([`Shard::from_env`]), only when asked.
//! - [`partition`] is deterministic (it depends on the inputs and their content, not on the
//!   machine or the order of the arguments) and keeps files that share an offline tube on one
//!   shard: with a cache per shard, the batch solves each distinct tube once, not once per
//!   file. Within that rule it balances the shards by the grid nodes of their distinct tubes.
//! - [`Summary`] is `--format json`'s document; [`merge`] joins the shards' summaries and
//!   refuses an incomplete or inconsistent set, so that a lost shard cannot read as a pass.

use crate::exit;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The summary document's schema name (its `schema` field).
pub const SUMMARY_SCHEMA: &str = "islc-verify-batch/1";

/// One shard of a batch: `index` of `count`, both 1-based as `--shard I/N` writes them.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
    /// Where it was read: `--shard`, or the environment variables of `--shard auto`.
    pub source: String,
}

/// The environment variables `--shard auto` reads, in this order: `(index, count, base)`,
/// where `base` is the first index's value (0 or 1) and a `count` of `None` means
/// `ISLC_SHARD_COUNT` gives it.
const SCHEDULERS: &[(&str, Option<&str>, usize)] = &[
    // Kubernetes Indexed Job: the pod's index; the completions count is not in the pod's
    // environment, so the Job sets ISLC_SHARD_COUNT.
    ("JOB_COMPLETION_INDEX", None, 0),
    // Slurm job array (`--array=0-3` or `1-4`): offset by SLURM_ARRAY_TASK_MIN.
    ("SLURM_ARRAY_TASK_ID", Some("SLURM_ARRAY_TASK_COUNT"), 0),
    // GitLab CI `parallel:`.
    ("CI_NODE_INDEX", Some("CI_NODE_TOTAL"), 1),
    // Buildkite `parallelism:`.
    ("BUILDKITE_PARALLEL_JOB", Some("BUILDKITE_PARALLEL_JOB_COUNT"), 0),
];

impl Shard {
    /// `I/N` (`1 ≤ I ≤ N`), or `auto` ([`Shard::from_env`] over `env`). `Err` is the usage
    /// error's message.
    pub fn parse(text: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<Shard, String> {
        if text == "auto" {
            return Shard::from_env(env);
        }
        let bad = || format!("invalid --shard `{text}`: give I/N with 1 <= I <= N (e.g. 2/4), or `auto`");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (i, n): (usize, usize) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if n == 0 || i == 0 || i > n {
            return Err(bad());
        }
        Ok(Shard { index: i, count: n, source: "--shard".into() })
    }

    /// The shard a scheduler gave this process: `ISLC_SHARD` (`I/N`), then the first of
    /// Kubernetes' `JOB_COMPLETION_INDEX` (0-based, with `ISLC_SHARD_COUNT`), Slurm's
    /// `SLURM_ARRAY_TASK_ID` (less `SLURM_ARRAY_TASK_MIN`, of `SLURM_ARRAY_TASK_COUNT`),
    /// GitLab's `CI_NODE_INDEX` (1-based, of `CI_NODE_TOTAL`) and Buildkite's
    /// `BUILDKITE_PARALLEL_JOB` (0-based, of `BUILDKITE_PARALLEL_JOB_COUNT`) that is set.
    pub fn from_env(env: &dyn Fn(&str) -> Option<String>) -> Result<Shard, String> {
        if let Some(s) = env("ISLC_SHARD") {
            let mut shard = Shard::parse(&s, &|_| None).map_err(|m| format!("ISLC_SHARD: {m}"))?;
            shard.source = "ISLC_SHARD".into();
            return Ok(shard);
        }
        let number = |name: &str| -> Result<Option<usize>, String> {
            match env(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| format!("--shard auto: {name}=`{v}` is not a whole number")),
            }
        };
        for &(index_var, count_var, base) in SCHEDULERS {
            let Some(raw) = number(index_var)? else { continue };
            let count_name = count_var.unwrap_or("ISLC_SHARD_COUNT");
            let count = number(count_name)?.ok_or_else(|| {
                format!(
                    "--shard auto: {index_var} is set but {count_name} is not: set it to the number of shards"
                )
            })?;
            let min = if index_var == "SLURM_ARRAY_TASK_ID" {
                number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0)
            } else {
                base
            };
            let Some(zero_based) = raw.checked_sub(min) else {
                return Err(format!("--shard auto: {index_var}={raw} is below its first index {min}"));
            };
            if count == 0 || zero_based >= count {
                return Err(format!(
                    "--shard auto: {index_var}={raw} is not one of {count} shards ({count_name}={count}, first index {min}; \
                     an array with a step other than 1 cannot be used)"
                ));
            }
            return Ok(Shard { index: zero_based + 1, count, source: format!("{index_var}, {count_name}") });
        }
        Err(format!(
            "--shard auto: no scheduler's index is set (ISLC_SHARD, {}); give --shard I/N",
            SCHEDULERS.iter().map(|s| s.0).collect::<Vec<_>>().join(", ")
        ))
    }
}

/// One input's offline tubes for [`partition`]: each tube's cache key and its cost (grid nodes).
pub type Tubes = Vec<(String, u64)>;

/// The shard (0-based) of each input: inputs connected by a shared offline tube (directly or
/// through others) form a group that stays on one shard; groups go, heaviest first (the grid
/// nodes of their distinct tubes; ties by their first input), to the least loaded shard (ties
/// to the lowest). An input with no tube (it does not check) weighs 1.
pub fn partition(inputs: &[Tubes], count: usize) -> Vec<usize> {
    let n = inputs.len();
    let count = count.max(1);
    // Union–find over inputs, joined through the first input that holds each key.
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut holder: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, tubes) in inputs.iter().enumerate() {
        for (key, _) in tubes {
            match holder.get(key.as_str()) {
                Some(&j) => {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    // The lower index is the root, so a group is named by its first input.
                    parent[a.max(b)] = a.min(b);
                }
                None => {
                    holder.insert(key, i);
                }
            }
        }
    }
    let mut groups: BTreeMap<usize, (Vec<usize>, BTreeMap<&str, u64>)> = BTreeMap::new();
    for (i, tubes) in inputs.iter().enumerate() {
        let root = find(&mut parent, i);
        let g = groups.entry(root).or_default();
        g.0.push(i);
        for (key, cost) in tubes {
            g.1.insert(key, *cost);
        }
    }
    let mut order: Vec<(u64, usize, Vec<usize>)> = groups
        .into_iter()
        .map(|(root, (members, keys))| (keys.values().sum::<u64>().max(1), root, members))
        .collect();
    order.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut load = vec![0u64; count];
    let mut shard = vec![0; n];
    for (weight, _, members) in order {
        let s = (0..count).min_by_key(|&s| (load[s], s)).expect("count >= 1");
        load[s] += weight;
        for m in members {
            shard[m] = s;
        }
    }
    shard
}

/// The worse of two exit codes for a batch: a usage or I/O error (2) over errors (1) over an
/// infeasible verdict (3) over success (0).
pub fn worst_exit(a: i32, b: i32) -> i32 {
    let rank = |c: i32| match c {
        exit::OK => 0,
        exit::INFEASIBLE => 1,
        exit::ERRORS => 2,
        _ => 3,
    };
    if rank(b) > rank(a) { b } else { a }
}

/// One input's result in a [`Summary`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileResult {
    /// The input as the batch names it.
    pub input: String,
    /// The shard (1-based) that verified it.
    pub shard: usize,
    /// Its results directory.
    pub out: String,
    /// Its exit code as `islc verify FILE` would have returned it.
    pub exit_code: i32,
    /// Its `report.json` (absent when the run did not complete: see the shard's stderr).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub report: Option<serde_json::Value>,
}

/// `islc verify FILE... --format json` with several files or a shard: the results of this
/// shard's inputs, and the whole batch's inputs and partition, so that [`merge`] can tell a
/// complete set of shards from an incomplete one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub schema: String,
    /// `None` for an unsharded batch, or for a merged one.
    pub shard: Option<Shard>,
    /// Every input of the batch, in the batch's order.
    pub inputs: Vec<String>,
    /// The shard (1-based) of each input, in the order of `inputs`.
    pub partition: Vec<usize>,
    /// This shard's inputs' results (every input's, when merged), in the order of `inputs`.
    pub files: Vec<FileResult>,
    /// The worst of the files' exit codes ([`worst_exit`]); 0 when there are none.
    pub exit_code: i32,
}

impl Summary {
    pub fn new(
        shard: Option<Shard>,
        inputs: Vec<String>,
        partition: Vec<usize>,
        files: Vec<FileResult>,
    ) -> Summary {
        let exit_code = files.iter().fold(exit::OK, |acc, f| worst_exit(acc, f.exit_code));
        Summary { schema: SUMMARY_SCHEMA.into(), shard, inputs, partition, files, exit_code }
    }
}

/// The batch's summary from its shards' (in any order): every input's result exactly once.
/// `Err` names what is wrong: summaries of different batches or partitions, an input given
/// twice, or the shards (and inputs) with no result.
pub fn merge(parts: &[Summary]) -> Result<Summary, String> {
    let first = parts.first().ok_or("no summaries to merge")?;
    for p in parts {
        if p.schema != SUMMARY_SCHEMA {
            return Err(format!("a summary of schema `{}` (this islc reads `{SUMMARY_SCHEMA}`)", p.schema));
        }
        if p.inputs != first.inputs || p.partition != first.partition {
            return Err("the summaries are of different batches (their inputs or partitions differ)".into());
        }
    }
    let mut by_input: BTreeMap<&str, &FileResult> = BTreeMap::new();
    for f in parts.iter().flat_map(|p| &p.files) {
        if !first.inputs.contains(&f.input) {
            return Err(format!("`{}` has a result but is not an input of the batch", f.input));
        }
        if by_input.insert(&f.input, f).is_some() {
            return Err(format!("`{}` has two results (a shard given twice?)", f.input));
        }
    }
    let missing: Vec<(usize, &str)> = first
        .inputs
        .iter()
        .zip(&first.partition)
        .filter(|(i, _)| !by_input.contains_key(i.as_str()))
        .map(|(i, &s)| (s, i.as_str()))
        .collect();
    if !missing.is_empty() {
        let mut shards: Vec<usize> = missing.iter().map(|m| m.0).collect();
        shards.dedup();
        let count = first.shard.as_ref().map_or(0, |s| s.count);
        return Err(format!(
            "incomplete: {} of {} inputs have no result; missing shard(s) {} of {count} (first: `{}`)",
            missing.len(),
            first.inputs.len(),
            shards.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
            missing[0].1
        ));
    }
    let files = first.inputs.iter().map(|i| by_input[i.as_str()].clone()).collect();
    Ok(Summary::new(None, first.inputs.clone(), first.partition.clone(), files))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(vars: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn shard_flags_and_schedulers() {
        let s = Shard::parse("2/4", &env(&[])).unwrap();
        assert_eq!((s.index, s.count), (2, 4));
        for bad in ["0/4", "5/4", "1/0", "2", "a/b", "-1/3"] {
            assert!(Shard::parse(bad, &env(&[])).is_err(), "{bad}");
        }
        let k8s =
            Shard::parse("auto", &env(&[("JOB_COMPLETION_INDEX", "0"), ("ISLC_SHARD_COUNT", "3")])).unwrap();
        assert_eq!((k8s.index, k8s.count), (1, 3));
        let e = Shard::parse("auto", &env(&[("JOB_COMPLETION_INDEX", "0")])).unwrap_err();
        assert!(e.contains("ISLC_SHARD_COUNT"), "{e}");
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert_eq!(Shard::parse("auto", &slurm).unwrap().index, 4);
        let step = env(&[
            ("SLURM_ARRAY_TASK_ID", "6"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert!(Shard::parse("auto", &step).is_err());
        let gitlab = env(&[("CI_NODE_INDEX", "1"), ("CI_NODE_TOTAL", "2")]);
        assert_eq!(Shard::parse("auto", &gitlab).unwrap().index, 1);
        let own = env(&[("ISLC_SHARD", "3/5"), ("JOB_COMPLETION_INDEX", "0")]);
        assert_eq!(Shard::parse("auto", &own).unwrap().index, 3);
        assert!(Shard::parse("auto", &env(&[])).unwrap_err().contains("no scheduler"));
        assert!(Shard::parse("auto", &env(&[("CI_NODE_INDEX", "x"), ("CI_NODE_TOTAL", "2")])).is_err());
    }

    fn tubes(keys: &[&str]) -> Tubes {
        keys.iter().map(|k| (k.to_string(), 100)).collect()
    }

    #[test]
    fn files_sharing_a_tube_stay_together_and_groups_balance() {
        // a–b share t1, b–c share t2 (so a, b, c are one group); d and e are alone.
        let inputs =
            vec![tubes(&["t1"]), tubes(&["t1", "t2"]), tubes(&["t2", "t3"]), tubes(&["t4"]), tubes(&["t5"])];
        let p = partition(&inputs, 2);
        assert_eq!(p[0], p[1]);
        assert_eq!(p[1], p[2]);
        // The group of three tubes (300) on one shard, the two singles (100 each) on the other.
        assert_eq!(p[3], p[4]);
        assert_ne!(p[0], p[3]);
        assert_eq!(partition(&inputs, 2), p, "deterministic");
        // More shards than groups: the extra shards are empty, nothing is lost.
        let p9 = partition(&inputs, 9);
        assert!(p9.iter().all(|&s| s < 9));
    }

    /// A small deterministic generator (the partition's properties over many random batches).
    fn lcg(seed: &mut u64) -> u64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *seed >> 33
    }

    #[test]
    fn every_partition_keeps_each_tube_on_one_shard_and_each_input_on_one() {
        let mut seed = 7;
        for _ in 0..300 {
            let n = 1 + (lcg(&mut seed) % 25) as usize;
            let count = 1 + (lcg(&mut seed) % 6) as usize;
            let inputs: Vec<Tubes> = (0..n)
                .map(|_| {
                    (0..lcg(&mut seed) % 4)
                        .map(|_| (format!("k{}", lcg(&mut seed) % 12), 1 + lcg(&mut seed) % 50))
                        .collect()
                })
                .collect();
            let p = partition(&inputs, count);
            assert_eq!(p.len(), n);
            assert!(p.iter().all(|&s| s < count));
            let mut shard_of_key: BTreeMap<&str, usize> = BTreeMap::new();
            for (i, t) in inputs.iter().enumerate() {
                for (k, _) in t {
                    let s = *shard_of_key.entry(k).or_insert(p[i]);
                    assert_eq!(s, p[i], "tube {k} on two shards");
                }
            }
            // Shards are used before any is loaded twice: with at least `count` groups, none is empty.
            let singles: Vec<Tubes> = (0..count.max(1)).map(|i| tubes(&[&format!("only{i}")])).collect();
            let q = partition(&singles, count);
            let mut used = q.clone();
            used.sort();
            used.dedup();
            assert_eq!(used.len(), count);
        }
    }

    fn result(input: &str, shard: usize, code: i32) -> FileResult {
        FileResult { input: input.into(), shard, out: format!("out/{input}"), exit_code: code, report: None }
    }

    #[test]
    fn exit_codes_aggregate_and_merges_refuse_gaps() {
        assert_eq!(worst_exit(0, 3), 3);
        assert_eq!(worst_exit(3, 1), 1);
        assert_eq!(worst_exit(1, 2), 2);
        assert_eq!(worst_exit(2, 0), 2);
        let inputs: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        let partition = vec![1, 2, 1];
        let shard = |i| Some(Shard { index: i, count: 2, source: "--shard".into() });
        let s1 = Summary::new(
            shard(1),
            inputs.clone(),
            partition.clone(),
            vec![result("a", 1, 0), result("c", 1, 3)],
        );
        let s2 = Summary::new(shard(2), inputs.clone(), partition.clone(), vec![result("b", 2, 0)]);
        assert_eq!(s1.exit_code, 3);
        let m = merge(&[s2.clone(), s1.clone()]).unwrap();
        assert_eq!(m.files.iter().map(|f| f.input.as_str()).collect::<Vec<_>>(), ["a", "b", "c"]);
        assert_eq!(m.exit_code, 3);
        assert!(m.shard.is_none());
        let e = merge(std::slice::from_ref(&s1)).unwrap_err();
        assert!(e.contains("missing shard(s) 2 of 2"), "{e}");
        assert!(merge(&[s1.clone(), s1.clone(), s2.clone()]).unwrap_err().contains("two results"));
        let other = Summary::new(shard(2), vec!["a".into()], vec![2], vec![]);
        assert!(merge(&[s1, other]).unwrap_err().contains("different batches"));
        // A merged summary round-trips through JSON and merges again (a merge of merges).
        let text = serde_json::to_string(&m).unwrap();
        let back: Summary = serde_json::from_str(&text).unwrap();
        assert_eq!(merge(&[back]).unwrap(), m);
    }
}
