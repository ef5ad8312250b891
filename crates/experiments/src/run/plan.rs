//! Runs split into independent jobs for a cluster: `plan` writes a run folder's `jobs.jsonl` (and
//! the files of GNU parallel, Slurm and Kubernetes), `job` runs one job, `merge` builds the outputs.
//!
//! A planned run is an ordinary run folder whose jobs are run by separate processes: each job keeps
//! its state and done marker in its own folder (see [`crate::run::folder::JobDir`]), its event
//! file and its agent file (if any) in the run folder's, all written atomically; a finished job
//! run again does nothing. What `job` and `merge` accept is checked by
//! [`crate::run::folder::RunDir`]. `merge` then runs the experiment as `--resume` would: every
//! job is done, so nothing trains, and the outputs are assembled from the jobs' saved rows exactly
//! as the single-process run assembles them. The engines only run the command lines.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use clap::Args;
use serde::Serialize;

use crate::files;
use crate::run::folder::{self, JobLine, RunDir, config_json, content_id};
use crate::run::settings::ExperimentConfig;
use crate::{CmdResult, Failure};

/// The flags of `plan` besides the experiment's own (they may come anywhere on the line).
#[derive(Args, Clone, Debug, Default)]
pub struct EngineArgs {
    /// Also write `slurm.sbatch` (a job array, one task per job) and `submit.sh` (submits it and a
    /// merge job that waits for it with `--dependency=afterok`).
    #[arg(long, global = true)]
    pub slurm: bool,
    /// An extra `#SBATCH` option for both Slurm scripts (repeatable), e.g. `--sbatch=--partition=cpu`
    /// or `--sbatch=--time=02:00:00`.
    #[arg(
        long = "sbatch",
        global = true,
        value_name = "OPTION",
        allow_hyphen_values = true
    )]
    pub sbatch: Vec<String>,
    /// Also write `job.yaml` (a Kubernetes indexed Job, one completion per job) and `merge.yaml`
    /// (the Job that merges, to apply once the first is complete).
    #[arg(long, global = true)]
    pub k8s: bool,
    /// The container image of the Kubernetes Jobs (it must hold the `experiments` binary).
    #[arg(long, global = true, default_value = "morl-logic:latest")]
    pub image: String,
    /// The PersistentVolumeClaim that holds the run folder; it is mounted in the containers at the
    /// run folder's parent folder, so the folder has the same path there as here.
    #[arg(long, global = true, default_value = "morl-runs")]
    pub pvc: String,
    /// The `experiments` executable the job command lines run (default: this one, by its absolute
    /// path, for hosts sharing the filesystem; in `job.yaml`, `experiments` on the image's PATH).
    #[arg(long, global = true, value_name = "PATH")]
    pub bin: Option<PathBuf>,
}

impl EngineArgs {
    /// Checks, before anything is written, that no value holds a control character: a newline
    /// in an `--sbatch` option would become a shell line of `slurm.sbatch`, one in `--image` or
    /// `--pvc` a YAML line of `job.yaml`.
    pub fn check(&self) -> Result<(), Failure> {
        let values = self
            .sbatch
            .iter()
            .map(|v| ("--sbatch", v))
            .chain([("--image", &self.image), ("--pvc", &self.pvc)]);
        for (flag, value) in values {
            if let Some(c) = value.chars().find(|c| c.is_control()) {
                return Err(Failure::input(format!(
                    "error: {flag} {value:?} holds the control character {c:?}; give each option \
                     as its own {flag} value, on one line"
                )));
            }
        }
        Ok(())
    }
}

/// `job`.
#[derive(Args, Debug)]
pub struct JobArgs {
    /// The planned run folder (written by `experiments plan … --out DIR`).
    pub dir: PathBuf,
    /// The job to run, from 0 (a line of `jobs.jsonl`); without it, `SLURM_ARRAY_TASK_ID` (Slurm
    /// job arrays) or else `JOB_COMPLETION_INDEX` (Kubernetes indexed Jobs) gives it.
    #[arg(long)]
    pub index: Option<usize>,
}

/// `merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The planned run folder whose jobs have all finished.
    pub dir: PathBuf,
}

/// What a planned run's command does: one job, or the merge of all of them.
#[derive(Clone, Copy, Debug)]
pub enum Stage {
    /// Run one job: the index from `--index` or the scheduler's environment.
    Job(Option<usize>),
    /// Build the outputs from the finished jobs.
    Merge,
}

/// One independent job of a run: its name, and its state folder relative to the run folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlannedJob {
    /// The job's name, unique in the run (`curriculum s0`, `5x5-2obj baselines 1 s0`).
    pub name: String,
    /// Its state folder, relative to the run folder (`jobs/<job>` or `<panel>/jobs/<job>`).
    pub dir: String,
}

/// The jobs named `labels` (as the run's progress bars and job folders name them) of a run, or
/// of the panel in the sub-folder `sub` of the run folder, whose labels start with `prefix`
/// (`""` for a run without panels). A panel's job is named by its folder and its label.
pub fn planned(sub: &str, prefix: &str, labels: Vec<String>) -> Vec<PlannedJob> {
    labels
        .into_iter()
        .map(|label| PlannedJob {
            dir: folder::job_folder(sub, &label),
            name: if sub.is_empty() {
                label
            } else {
                format!("{sub} {}", label.strip_prefix(prefix).unwrap_or(&label))
            },
        })
        .collect()
}

/// `s` quoted for a POSIX shell (unchanged when it needs no quotes).
fn sh_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_./-=:,+@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// A string as a YAML scalar (a JSON string is a valid double-quoted YAML scalar).
fn yaml_str(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

fn text_of(path: &Path) -> String {
    path.to_string_lossy().into_owned()
}

/// The lines of `jobs.jsonl` for `jobs` of the run in `root`, run by `bin`.
fn job_lines(
    root: &Path,
    experiment: &str,
    config: &str,
    jobs: &[PlannedJob],
    bin: &Path,
) -> Vec<JobLine> {
    jobs.iter()
        .enumerate()
        .map(|(index, j)| JobLine {
            index,
            id: content_id(experiment, config, Some(&j.name)),
            name: j.name.clone(),
            dir: j.dir.clone(),
            command: format!(
                "{} job {} --index {index}",
                sh_quote(&text_of(bin)),
                sh_quote(&text_of(root))
            ),
        })
        .collect()
}

/// The executable that job command lines run: `--bin`, else this one by its absolute path.
fn this_bin(engines: &EngineArgs) -> Result<PathBuf, Failure> {
    match &engines.bin {
        Some(b) => Ok(b.clone()),
        None => std::env::current_exe()
            .map_err(|e| Failure::other(format!("cannot find this executable's path: {e}"))),
    }
}

/// Writes the plan of a run whose folder and `config.json` are written: `jobs.jsonl`,
/// `commands.txt` (one command line per job, for GNU parallel) and, as asked, the Slurm and
/// Kubernetes files; prints how to run them.
pub fn write_plan<C: Serialize>(
    dir: &RunDir,
    experiment: &str,
    config: &C,
    jobs: &[PlannedJob],
    engines: &EngineArgs,
) -> CmdResult {
    if jobs.is_empty() {
        return Err(Failure::input(format!(
            "error: the {experiment} run has no jobs to plan"
        )));
    }
    for key in [
        |j: &PlannedJob| j.dir.clone(),
        |j: &PlannedJob| j.name.clone(),
    ] {
        let mut keys: Vec<String> = jobs.iter().map(key).collect();
        keys.sort_unstable();
        if let Some(w) = keys.windows(2).find(|w| w[0] == w[1]) {
            return Err(Failure::other(format!(
                "two jobs of the plan share the name or folder {}",
                w[0]
            )));
        }
    }
    let root = std::path::absolute(dir.root())
        .map_err(|e| files::io_failure("resolve", dir.root(), &e))?;
    let bin = this_bin(engines)?;
    let config = config_json(config)?;
    let lines = job_lines(&root, experiment, &config, jobs, &bin);
    let mut jsonl = String::new();
    let mut commands = String::new();
    for l in &lines {
        jsonl.push_str(&serde_json::to_string(l).map_err(Failure::other)?);
        jsonl.push('\n');
        commands.push_str(&l.command);
        commands.push('\n');
    }
    let at = RunDir::open(&root);
    at.create_folder(folder::LOGS)?;
    let mut written = vec![
        at.write(folder::JOBS_JSONL, &jsonl)?,
        at.write(folder::COMMANDS, &commands)?,
    ];
    let run_id = content_id(experiment, &config, None);
    let n = lines.len();
    let (bin_s, root_s) = (sh_quote(&text_of(&bin)), sh_quote(&text_of(&root)));
    if engines.slurm {
        let (sbatch, submit) = slurm_files(experiment, n, &text_of(&bin), &root, &engines.sbatch);
        written.push(at.write(folder::SLURM_SCRIPT, &sbatch)?);
        let path = at.write(folder::SLURM_SUBMIT, &submit)?;
        make_executable(&path)?;
        written.push(path);
    }
    if engines.k8s {
        let k8s_bin = engines
            .bin
            .as_ref()
            .map_or_else(|| "experiments".to_string(), |b| text_of(b));
        let (job, merge) = k8s_files(experiment, &run_id, n, &k8s_bin, &root, engines)?;
        written.push(at.write(folder::K8S_JOB, &job)?);
        written.push(at.write(folder::K8S_MERGE, &merge)?);
    }
    let mut out = std::io::stdout().lock();
    let _ = writeln!(
        out,
        "planned {n} jobs of `{experiment}` in {}",
        root.display()
    );
    for f in &written {
        let _ = writeln!(out, "wrote {}", f.display());
    }
    let _ = writeln!(
        out,
        "run the jobs (in any order, on any machines that share the folder), e.g. \
         `parallel < {root_s}/{commands}`{slurm}{k8s}, then `{bin_s} merge {root_s}`",
        commands = folder::COMMANDS,
        slurm = if engines.slurm {
            format!(
                " or `{root_s}/{}` (Slurm, merges too)",
                folder::SLURM_SUBMIT
            )
        } else {
            String::new()
        },
        k8s = if engines.k8s {
            format!(
                " or `kubectl apply -f {root_s}/{}` (then {})",
                folder::K8S_JOB,
                folder::K8S_MERGE
            )
        } else {
            String::new()
        },
    );
    Ok(())
}

fn make_executable(path: &Path) -> Result<(), Failure> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
            .map_err(|e| files::io_failure("set the permissions of", path, &e))?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

/// `slurm.sbatch` (the array job) and `submit.sh` (submits it, then the merge job after it).
fn slurm_files(
    experiment: &str,
    n: usize,
    bin: &str,
    root: &Path,
    extra: &[String],
) -> (String, String) {
    let root_s = sh_quote(&text_of(root));
    let logs = text_of(&root.join(folder::LOGS));
    let bin_s = sh_quote(bin);
    let options: String = extra.iter().map(|o| format!("#SBATCH {o}\n")).collect();
    let flags: String = extra.iter().map(|o| format!("{} ", sh_quote(o))).collect();
    let last = n - 1;
    let sbatch = format!(
        r#"#!/bin/bash
# The {n} jobs of a planned `{experiment}` run as one Slurm job array (written by
# `experiments plan --slurm`); each task runs job SLURM_ARRAY_TASK_ID. Submit with submit.sh,
# which also queues the merge.
#SBATCH --job-name=morl-{experiment}
#SBATCH --array=0-{last}
#SBATCH --output={logs}/slurm-%A_%a.out
{options}set -euo pipefail
exec {bin_s} job {root_s}
"#
    );
    let wrap = sh_quote(&format!("{bin_s} merge {root_s}"));
    let submit = format!(
        r#"#!/bin/bash
# Submits the job array of a planned `{experiment}` run and a merge job that starts once every
# task has succeeded (--dependency=afterok); written by `experiments plan --slurm`.
set -euo pipefail
array=$(sbatch --parsable {root_s}/{script})
array=${{array%%;*}}
merge=$(sbatch --parsable --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
  --job-name=morl-{experiment}-merge --output={logs_q} {flags}--wrap={wrap})
merge=${{merge%%;*}}
echo "submitted job array $array ({n} tasks) and merge job $merge"
"#,
        logs_q = sh_quote(&format!("{logs}/slurm-merge-%j.out")),
        script = folder::SLURM_SCRIPT,
    );
    (sbatch, submit)
}

/// `job.yaml` (the indexed Job of the run's jobs) and `merge.yaml` (the Job that merges).
fn k8s_files(
    experiment: &str,
    run_id: &str,
    n: usize,
    bin: &str,
    root: &Path,
    engines: &EngineArgs,
) -> Result<(String, String), Failure> {
    let mount = root
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .ok_or_else(|| {
            Failure::input(format!(
                "error: --k8s: the run folder {} needs a parent folder to mount the PVC at",
                root.display()
            ))
        })?;
    let name = format!("morl-{}-{}", safe_k8s(experiment), &run_id[..8]);
    let (image, mount, pvc) = (
        yaml_str(&engines.image),
        yaml_str(&text_of(mount)),
        yaml_str(&engines.pvc),
    );
    let root_s = text_of(root);
    let body = |about: &str, job_name: &str, counts: &str, verb: &str| {
        let cmd = [bin, verb, root_s.as_str()]
            .iter()
            .map(|a| yaml_str(a))
            .collect::<Vec<_>>()
            .join(", ");
        format!(
            r#"# {about} of a planned `{experiment}` run (written by `experiments plan --k8s`).
apiVersion: batch/v1
kind: Job
metadata:
  name: {job_name}
  labels:
    app: morl-logic
    run: {name}
spec:
{counts}  template:
    metadata:
      labels:
        app: morl-logic
        run: {name}
    spec:
      restartPolicy: Never
      containers:
        - name: experiments
          image: {image}
          imagePullPolicy: IfNotPresent
          command: [{cmd}]
          volumeMounts:
            - name: runs
              mountPath: {mount}
      volumes:
        - name: runs
          persistentVolumeClaim:
            claimName: {pvc}
"#
        )
    };
    let indexed = format!(
        "  completionMode: Indexed\n  completions: {n}\n  parallelism: {n}\n  backoffLimit: {}\n",
        3 * n
    );
    let job = body(
        "The jobs, one completion each (its index in JOB_COMPLETION_INDEX)",
        &name,
        &indexed,
        "job",
    );
    let merge = body(
        "The merge, to apply once job.yaml's Job is complete",
        &format!("{name}-merge"),
        "  backoffLimit: 2\n",
        "merge",
    );
    Ok((job, merge))
}

/// `s` as part of a Kubernetes name (lower-case letters, digits and `-`).
fn safe_k8s(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect()
}

/// The experiment recorded in a run folder's `config.json` (see [`RunDir::experiment`]).
///
/// # Errors
/// An input error naming the folder if it has no readable run record.
pub fn experiment_of(dir: &Path) -> Result<String, Failure> {
    RunDir::open(dir).experiment()
}

/// The job index of `job`: `--index`, else `SLURM_ARRAY_TASK_ID`, else `JOB_COMPLETION_INDEX`.
fn job_index(flag: Option<usize>, n: usize) -> Result<usize, Failure> {
    let (i, from) = match flag {
        Some(i) => (i, "--index".to_string()),
        None => {
            let var = ["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"]
                .into_iter()
                .find_map(|v| std::env::var(v).ok().map(|x| (v, x)));
            let Some((name, value)) = var else {
                return Err(Failure::input(
                    "error: no job index: give --index I, or run under a Slurm job array \
                     (SLURM_ARRAY_TASK_ID) or a Kubernetes indexed Job (JOB_COMPLETION_INDEX)",
                ));
            };
            let i = value.trim().parse::<usize>().map_err(|_| {
                Failure::input(format!(
                    "error: {name} = {value:?} is not a job index (a whole number from 0)"
                ))
            })?;
            (i, name.to_string())
        }
    };
    if n == 0 {
        return Err(Failure::input("error: the planned run lists no jobs"));
    }
    if i >= n {
        return Err(Failure::input(format!(
            "error: {from} = {i} is out of range: the run has {n} jobs (0 to {})",
            n - 1
        )));
    }
    Ok(i)
}

/// Runs a stage of the planned run in `dir` of the experiment `C`: reads its configuration from
/// `config.json` (nothing there is rewritten), checks `jobs.jsonl` against the jobs `jobs_of`
/// lists, then for [`Stage::Job`] runs `exec(Some(i))` for the one job `i` (nothing if it is
/// done), and for [`Stage::Merge`] checks that every job is done and runs `exec(None)`.
pub fn run_stage<C: ExperimentConfig>(
    dir: &Path,
    stage: Stage,
    jobs_of: impl FnOnce(&C, &RunDir, &Device) -> Result<Vec<PlannedJob>, Failure>,
    exec: impl FnOnce(&C, &RunDir, &Device, Option<usize>) -> CmdResult,
) -> CmdResult {
    let run = RunDir::open(dir);
    let record = run.planned(C::NAME)?;
    let (device, backend) = crate::backend::device().map_err(Failure::other)?;
    let config: C = record.config(backend)?;
    let jobs = jobs_of(&config, &run, &device)?;
    let lines = run.listed_jobs(&config, &jobs)?;
    match stage {
        Stage::Job(flag) => {
            let i = job_index(flag, lines.len())?;
            let line = &lines[i];
            if run.is_done(line)? {
                println!("job {i} ({}) is done already", line.name);
                return Ok(());
            }
            crate::run::settings::on_interrupt(format!(
                "job {i}'s last saved state is in {}; run the same `job` command to continue it",
                run.job_dir(line).display()
            ));
            let start = std::time::Instant::now();
            exec(&config, &run, &device, Some(i))?;
            if !run.is_done(line)? {
                return Err(Failure::other(format!(
                    "job {i} ({}) ended without its done marker in {}",
                    line.name,
                    run.job_dir(line).display()
                )));
            }
            println!(
                "job {i} ({}) done in {:.1} s",
                line.name,
                start.elapsed().as_secs_f64()
            );
            Ok(())
        }
        Stage::Merge => {
            run.check_merge(&lines)?;
            exec(&config, &run, &device, None)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_quoting_survives_spaces_and_quotes() {
        assert_eq!(sh_quote("/a/b-c.d"), "/a/b-c.d");
        assert_eq!(sh_quote("a b"), "'a b'");
        assert_eq!(sh_quote("it's"), r"'it'\''s'");
        assert_eq!(sh_quote(""), "''");
    }

    #[test]
    fn job_folders_follow_the_runs_layout() {
        let jobs = planned(
            "5x5-2obj",
            "5x5/2 ",
            vec!["5x5/2 curriculum s0".into(), "baselines 1 s0".into()],
        );
        assert_eq!(jobs[0].dir, "5x5-2obj/jobs/5x5-2-curriculum-s0");
        assert_eq!(jobs[0].name, "5x5-2obj curriculum s0");
        assert_eq!(jobs[1].dir, "5x5-2obj/jobs/baselines-1-s0");
        assert_eq!(jobs[1].name, "5x5-2obj baselines 1 s0");
        let jobs = planned("", "", vec!["baselines 1 s0".into()]);
        assert_eq!(jobs[0].dir, "jobs/baselines-1-s0");
        assert_eq!(jobs[0].name, "baselines 1 s0");
    }

    #[test]
    fn the_index_comes_from_the_flag_and_is_bounded() {
        assert_eq!(job_index(Some(2), 3).unwrap(), 2);
        let Err(Failure::Input(m)) = job_index(Some(3), 3) else {
            panic!("index 3 of 3 jobs")
        };
        assert!(m.contains("out of range") && m.contains("0 to 2"), "{m}");
        assert!(matches!(job_index(Some(0), 0), Err(Failure::Input(m)) if m.contains("no jobs")));
    }

    #[test]
    fn slurm_scripts_name_the_array_and_the_dependency() {
        let (sbatch, submit) = slurm_files(
            "grid",
            12,
            "/bin/experiments",
            Path::new("/r/g"),
            &["--time=01:00:00".into()],
        );
        assert!(sbatch.contains("#SBATCH --array=0-11\n"), "{sbatch}");
        assert!(sbatch.contains("#SBATCH --time=01:00:00\n"), "{sbatch}");
        assert!(
            sbatch.ends_with("exec /bin/experiments job /r/g\n"),
            "{sbatch}"
        );
        assert!(
            submit.contains("--dependency=afterok:\"$array\""),
            "{submit}"
        );
        assert!(submit.contains("--time=01:00:00 "), "{submit}");
        assert!(
            submit.contains("--wrap='/bin/experiments merge /r/g'"),
            "{submit}"
        );
    }

    #[test]
    fn the_k8s_manifest_is_an_indexed_job_over_the_pvc() {
        let engines = EngineArgs {
            image: "reg.example/morl:1".into(),
            pvc: "runs-pvc".into(),
            ..EngineArgs::default()
        };
        let (job, merge) = k8s_files(
            "zero-shot",
            "0123456789abcdef",
            5,
            "experiments",
            Path::new("/data/zs"),
            &engines,
        )
        .unwrap();
        for want in [
            "name: morl-zero-shot-01234567\n",
            "completionMode: Indexed\n",
            "completions: 5\n",
            "image: \"reg.example/morl:1\"\n",
            "command: [\"experiments\", \"job\", \"/data/zs\"]\n",
            "mountPath: \"/data\"\n",
            "claimName: \"runs-pvc\"\n",
        ] {
            assert!(job.contains(want), "{want} in\n{job}");
        }
        assert!(merge.contains("name: morl-zero-shot-01234567-merge\n"));
        assert!(merge.contains("\"merge\", \"/data/zs\""));
        assert!(!merge.contains("Indexed"));
    }
}
