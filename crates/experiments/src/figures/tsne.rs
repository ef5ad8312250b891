//! Exact t-SNE (van der Maaten & Hinton, 2008) of spec encodings, for the paper's encoding figure.
//!
//! Written here rather than taken from a crate: the crates we tried sum in parallel and give a
//! different picture on every run, and one `--seed` must fix every number a run writes. For the
//! figure's 1,600 points the exact O(n²) algorithm takes seconds.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Embeds `points` (all of one dimension) into 2-D with `epochs` iterations; deterministic for a
/// seed. Perplexity is 30, capped at `(n − 1) / 3` for small inputs.
pub fn embed(points: &[Vec<f32>], seed: u64, epochs: usize) -> Vec<(f64, f64)> {
    let n = points.len();
    if n < 4 {
        return (0..n)
            .map(|i| {
                let a = i as f64 / n.max(1) as f64 * std::f64::consts::TAU;
                (a.cos(), a.sin())
            })
            .collect();
    }
    let perplexity = 30.0f64.min((n - 1) as f64 / 3.0);
    let p = joint_probabilities(points, perplexity);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1e-4).unwrap_or_else(|_| unreachable!("valid deviation"));
    let mut y: Vec<f64> = (0..2 * n).map(|_| normal.sample(&mut rng)).collect();
    let mut velocity = vec![0.0f64; 2 * n];
    let mut gains = vec![1.0f64; 2 * n];
    let learning_rate = (n as f64 / 12.0 / 4.0).max(50.0);
    let mut num = vec![0.0f64; n * n];
    let mut grad = vec![0.0f64; 2 * n];
    for it in 0..epochs.max(1) {
        let exaggeration = if it < 250 { 12.0 } else { 1.0 };
        let momentum = if it < 250 { 0.5 } else { 0.8 };
        // Student-t similarities of the current embedding.
        let mut z = 0.0;
        for i in 0..n {
            for j in (i + 1)..n {
                let dx = y[2 * i] - y[2 * j];
                let dy = y[2 * i + 1] - y[2 * j + 1];
                let q = 1.0 / (1.0 + dx * dx + dy * dy);
                num[i * n + j] = q;
                num[j * n + i] = q;
                z += 2.0 * q;
            }
        }
        grad.iter_mut().for_each(|g| *g = 0.0);
        for i in 0..n {
            let (mut gx, mut gy) = (0.0, 0.0);
            for j in 0..n {
                if i == j {
                    continue;
                }
                let q = num[i * n + j];
                let m = (exaggeration * p[i * n + j] - q / z) * q;
                gx += m * (y[2 * i] - y[2 * j]);
                gy += m * (y[2 * i + 1] - y[2 * j + 1]);
            }
            grad[2 * i] = 4.0 * gx;
            grad[2 * i + 1] = 4.0 * gy;
        }
        for k in 0..2 * n {
            gains[k] = if (grad[k] > 0.0) != (velocity[k] > 0.0) {
                gains[k] + 0.2
            } else {
                (gains[k] * 0.8).max(0.01)
            };
            velocity[k] = momentum * velocity[k] - learning_rate * gains[k] * grad[k];
            y[k] += velocity[k];
        }
        // Keep the embedding centred.
        for d in 0..2 {
            let mean = (0..n).map(|i| y[2 * i + d]).sum::<f64>() / n as f64;
            (0..n).for_each(|i| y[2 * i + d] -= mean);
        }
    }
    (0..n).map(|i| (y[2 * i], y[2 * i + 1])).collect()
}

/// Symmetrised input similarities `p_ij`, each row's Gaussian width found by bisection so that
/// its entropy matches `log(perplexity)`.
fn joint_probabilities(points: &[Vec<f32>], perplexity: f64) -> Vec<f64> {
    let n = points.len();
    let mut d = vec![0.0f64; n * n];
    for i in 0..n {
        for j in (i + 1)..n {
            let s: f64 = points[i]
                .iter()
                .zip(&points[j])
                .map(|(a, b)| f64::from(a - b).powi(2))
                .sum();
            d[i * n + j] = s;
            d[j * n + i] = s;
        }
    }
    let target = perplexity.ln();
    let mut p = vec![0.0f64; n * n];
    for i in 0..n {
        let row = &d[i * n..(i + 1) * n];
        let (mut lo, mut hi, mut beta) = (0.0f64, f64::INFINITY, 1.0f64);
        for _ in 0..64 {
            let mut sum = 0.0;
            let mut weighted = 0.0;
            for (j, &dij) in row.iter().enumerate() {
                if j != i {
                    let v = (-dij * beta).exp();
                    sum += v;
                    weighted += dij * v;
                }
            }
            let sum = sum.max(1e-300);
            let entropy = sum.ln() + beta * weighted / sum;
            if (entropy - target).abs() < 1e-5 {
                break;
            }
            if entropy > target {
                lo = beta;
                beta = if hi.is_infinite() {
                    beta * 2.0
                } else {
                    (beta + hi) / 2.0
                };
            } else {
                hi = beta;
                beta = (beta + lo) / 2.0;
            }
        }
        let sum: f64 = (0..n)
            .filter(|&j| j != i)
            .map(|j| (-row[j] * beta).exp())
            .sum::<f64>()
            .max(1e-300);
        for j in 0..n {
            if j != i {
                p[i * n + j] = (-row[j] * beta).exp() / sum;
            }
        }
    }
    let mut joint = vec![0.0f64; n * n];
    for i in 0..n {
        for j in 0..n {
            joint[i * n + j] = ((p[i * n + j] + p[j * n + i]) / (2.0 * n as f64)).max(1e-12);
        }
    }
    joint
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separates_two_clusters_and_is_seeded() {
        let mut pts = Vec::new();
        for i in 0..20 {
            let d = i as f32 * 1e-2;
            pts.push(vec![d, 0.0, d]);
            pts.push(vec![5.0 + d, 5.0, 5.0 - d]);
        }
        let a = embed(&pts, 7, 400);
        let b = embed(&pts, 7, 400);
        assert_eq!(a.len(), 40);
        // Every point's nearest neighbour in the picture is from its own cluster (even/odd).
        for (i, p) in a.iter().enumerate() {
            let nearest = (0..a.len())
                .filter(|&j| j != i)
                .min_by(|&x, &y| {
                    let d = |q: &(f64, f64)| (q.0 - p.0).powi(2) + (q.1 - p.1).powi(2);
                    d(&a[x]).total_cmp(&d(&a[y]))
                })
                .unwrap();
            assert_eq!(nearest % 2, i % 2, "point {i}");
        }
        // Same seed, same picture; another seed, another picture.
        assert_eq!(a, b);
        assert_ne!(a, embed(&pts, 8, 400));
    }

    #[test]
    fn tiny_inputs_do_not_panic() {
        assert_eq!(embed(&[], 0, 10).len(), 0);
        assert_eq!(embed(&[vec![1.0]], 0, 10).len(), 1);
        assert_eq!(embed(&[vec![1.0], vec![2.0], vec![3.0]], 0, 10).len(), 3);
        assert_eq!(embed(&vec![vec![0.5; 4]; 6], 0, 10).len(), 6);
    }
}
