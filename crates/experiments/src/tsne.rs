//! t-SNE of spec encodings (exact t-SNE from `bhtsne`), seeded: the initial embedding comes from
//! our own ChaCha stream, so one `--seed` fixes the picture.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Embeds `points` (all of one dimension) into 2-D. Perplexity is capped so that small inputs
/// (smoke tests) stay valid: bhtsne needs `n - 1 >= 3 * perplexity`.
pub fn embed(points: &[Vec<f32>], seed: u64, epochs: usize) -> Vec<(f64, f64)> {
    let n = points.len();
    if n < 2 {
        return points.iter().map(|_| (0.0, 0.0)).collect();
    }
    let perplexity = (30.0f32).min(((n - 1) as f32 / 3.0).floor()).max(1.0);
    if n < 5 || (n - 1) < 3 * perplexity as usize {
        // Too few points for t-SNE: place them on a circle, deterministically.
        return (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                (a.cos(), a.sin())
            })
            .collect();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0f32, 1e-4).unwrap_or_else(|_| unreachable_normal());
    let init: Vec<f32> = (0..n * 2).map(|_| normal.sample(&mut rng)).collect();
    let samples: Vec<&[f32]> = points.iter().map(|p| p.as_slice()).collect();
    let mut tsne = bhtsne::tSNE::<f32, &[f32], 2>::new(&samples);
    tsne.perplexity(perplexity)
        .epochs(epochs.max(10))
        .initial_embedding(init)
        .exact(|a, b| {
            a.iter()
                .zip(b.iter())
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f32>()
        });
    tsne.embedding()
        .chunks(2)
        .map(|c| (f64::from(c[0]), f64::from(c[1])))
        .collect()
}

fn unreachable_normal() -> Normal<f32> {
    // Normal::new only fails for a negative or NaN deviation; 1e-4 is neither.
    Normal::new(0.0, 1.0).expect("a valid normal distribution")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separates_two_clusters_and_is_seeded() {
        let mut pts = Vec::new();
        for i in 0..20 {
            let d = i as f32 * 1e-3;
            pts.push(vec![0.0 + d, 0.0, 0.0]);
            pts.push(vec![5.0 + d, 5.0, 5.0]);
        }
        let a = embed(&pts, 7, 1000);
        let b = embed(&pts, 7, 1000);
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
        // Same seed, same picture.
        assert_eq!(a, b);
    }

    #[test]
    fn tiny_inputs_do_not_panic() {
        assert_eq!(embed(&[], 0, 10).len(), 0);
        assert_eq!(embed(&[vec![1.0]], 0, 10).len(), 1);
        assert_eq!(embed(&[vec![1.0], vec![2.0], vec![3.0]], 0, 10).len(), 3);
    }
}
