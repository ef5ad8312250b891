//! The job pool: independent jobs (agents, chunks of baselines) on worker threads, and how many
//! threads to use. Jobs are independent and seeded, so results do not depend on the thread count.

use std::sync::Mutex;

use crate::Failure;

/// An independent unit of work for [`run_jobs`].
pub type Job<'a, R> = Box<dyn FnOnce() -> Result<R, Failure> + Send + 'a>;

/// The jobs of a run, named `labels` in job order (what `plan` lists): with `only = Some(i)`
/// just job `i`, a planned run's one job (its results stay in its job folder: `None`), else all
/// of them on `threads` workers, results in job order. `run` names the run in errors; a job
/// count that differs from the names is an internal error.
pub fn run_named<'a, R: Send>(
    threads: usize,
    jobs: Vec<Job<'a, R>>,
    labels: &[String],
    only: Option<usize>,
    run: &str,
) -> Result<Option<Vec<R>>, Failure> {
    if jobs.len() != labels.len() {
        return Err(Failure::other(format!(
            "{run} has {} jobs but {} job names",
            jobs.len(),
            labels.len()
        )));
    }
    match only {
        Some(i) => {
            let job = jobs.into_iter().nth(i).ok_or_else(|| {
                Failure::other(format!(
                    "job {i} of {run}'s {} does not exist",
                    labels.len()
                ))
            })?;
            job()?;
            Ok(None)
        }
        None => run_jobs(threads, jobs).map(Some),
    }
}

/// Runs independent jobs on `threads` worker threads; results come back in job order.
pub fn run_jobs<'a, R: Send>(threads: usize, jobs: Vec<Job<'a, R>>) -> Result<Vec<R>, Failure> {
    let n = jobs.len();
    let queue: Mutex<Vec<(usize, Job<'a, R>)>> =
        Mutex::new(jobs.into_iter().enumerate().rev().collect());
    let results: Mutex<Vec<Option<Result<R, Failure>>>> =
        Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, n.max(1)) {
            s.spawn(|| {
                loop {
                    let next = queue.lock().map(|mut q| q.pop()).unwrap_or(None);
                    let Some((i, job)) = next else { break };
                    let r = job();
                    let failed = r.is_err();
                    if let Ok(mut res) = results.lock() {
                        res[i] = Some(r);
                    }
                    if failed {
                        // Drain the queue: one failure ends the run.
                        if let Ok(mut q) = queue.lock() {
                            q.clear();
                        }
                    }
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| Failure::other("a worker thread panicked"))?;
    let mut out = Vec::with_capacity(n);
    for r in results {
        match r {
            Some(Ok(v)) => out.push(v),
            Some(Err(e)) => return Err(e),
            None => return Err(Failure::other("a job did not run (an earlier job failed)")),
        }
    }
    Ok(out)
}

/// Worker threads to use: `--threads` or the machine's parallelism.
pub fn threads(requested: Option<usize>) -> usize {
    requested
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_keep_their_order_and_stop_on_failure() {
        let jobs: Vec<Job<'static, usize>> = (0..6usize)
            .map(|i| Box::new(move || Ok(i * 10)) as Box<_>)
            .collect();
        assert_eq!(run_jobs(3, jobs).unwrap(), vec![0, 10, 20, 30, 40, 50]);
        let jobs: Vec<Job<'static, usize>> = vec![
            Box::new(|| Ok(1usize)),
            Box::new(|| Err(Failure::other("boom"))),
        ];
        assert!(run_jobs(1, jobs).is_err());
    }
}
