//! Interned observations: the replay buffer stores a `u32` id per observation and this table
//! holds each distinct observation once.
//!
//! A tabular world (the navigation grids, the MO-Gymnasium ports) has few distinct observations,
//! so a buffer of 10⁵ transitions over a 400-cell one-hot world holds 400 rows instead of 2·10⁵.
//! Any other environment works too: [`ObsTable::compact`] drops the rows no stored transition
//! uses any more, so memory stays bounded by the buffer's capacity.

use std::collections::HashMap;

/// Distinct observations of one dimension, by id.
#[derive(Clone, Debug, Default)]
pub struct ObsTable {
    dim: usize,
    /// Row-major `[len × dim]`.
    rows: Vec<f32>,
    /// Exact bits of a row → its id.
    index: HashMap<Box<[u32]>, u32>,
    /// Scratch for the bits of the row being looked up (no allocation per lookup).
    key: Vec<u32>,
}

impl PartialEq for ObsTable {
    fn eq(&self, other: &Self) -> bool {
        self.dim == other.dim
            && self.rows.len() == other.rows.len()
            && self
                .rows
                .iter()
                .zip(&other.rows)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

impl ObsTable {
    /// An empty table of observations with `dim` values each.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            ..Self::default()
        }
    }

    /// The observation size.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of distinct observations stored.
    pub fn len(&self) -> usize {
        self.rows.len().checked_div(self.dim).unwrap_or(0)
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The id of `obs` (its first `dim` values), adding it if new.
    ///
    /// # Panics
    /// If `obs` is shorter than `dim`.
    pub fn intern(&mut self, obs: &[f32]) -> u32 {
        let obs = &obs[..self.dim];
        self.key.clear();
        self.key.extend(obs.iter().map(|x| x.to_bits()));
        if let Some(&id) = self.index.get(self.key.as_slice()) {
            return id;
        }
        let id = self.len() as u32;
        self.index.insert(self.key.clone().into_boxed_slice(), id);
        self.rows.extend_from_slice(obs);
        id
    }

    /// The observation of `id`.
    ///
    /// # Panics
    /// If `id` is not a stored id.
    pub fn get(&self, id: u32) -> &[f32] {
        let i = id as usize * self.dim;
        &self.rows[i..i + self.dim]
    }

    /// Appends the observations of `ids` to `out` (row-major).
    pub fn gather(&self, ids: impl IntoIterator<Item = u32>, out: &mut Vec<f32>) {
        for id in ids {
            out.extend_from_slice(self.get(id));
        }
    }

    /// Keeps only the rows whose ids appear in `ids` and renumbers those ids in place (in order
    /// of first appearance), so that the table holds only what is still referenced.
    pub fn compact<'a>(&mut self, ids: impl IntoIterator<Item = &'a mut u32>) {
        let mut remap: HashMap<u32, u32> = HashMap::new();
        let mut rows = Vec::new();
        for id in ids {
            let next = remap.len() as u32;
            let new = *remap.entry(*id).or_insert_with(|| {
                rows.extend_from_slice(self.get(*id));
                next
            });
            *id = new;
        }
        self.rows = rows;
        self.rebuild_index();
    }

    fn rebuild_index(&mut self) {
        self.index = (0..self.len() as u32)
            .map(|id| {
                let bits: Box<[u32]> = self.get(id).iter().map(|x| x.to_bits()).collect();
                (bits, id)
            })
            .collect();
    }

    /// The table as bytes: `dim`, row count (both `u64`), then the rows' `f32` bits (little
    /// endian).
    pub fn to_bytes(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&(self.dim as u64).to_le_bytes());
        out.extend_from_slice(&(self.len() as u64).to_le_bytes());
        for x in &self.rows {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// Reads [`Self::to_bytes`] from the front of `bytes`, returning the table and the rest.
    pub fn from_bytes(bytes: &[u8]) -> Option<(Self, &[u8])> {
        let word = |i: usize| -> Option<usize> {
            let b = bytes.get(i * 8..i * 8 + 8)?;
            usize::try_from(u64::from_le_bytes(b.try_into().ok()?)).ok()
        };
        let (dim, n) = (word(0)?, word(1)?);
        let len = dim.checked_mul(n)?.checked_mul(4)?;
        let body = bytes.get(16..16usize.checked_add(len)?)?;
        let mut table = Self::new(dim);
        table.rows = body
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        table.rebuild_index();
        if table.index.len() != n {
            return None; // duplicate rows: not a table this crate wrote
        }
        Some((table, &bytes[16 + len..]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interning_gives_one_id_per_distinct_row() {
        let mut t = ObsTable::new(2);
        assert_eq!(t.intern(&[1.0, 0.0]), 0);
        assert_eq!(t.intern(&[0.0, 1.0, 9.0]), 1); // extra values are ignored
        assert_eq!(t.intern(&[1.0, 0.0]), 0);
        assert_eq!(t.len(), 2);
        assert_eq!(t.get(1), &[0.0, 1.0]);
        let mut out = Vec::new();
        t.gather([1, 0, 1], &mut out);
        assert_eq!(out, vec![0.0, 1.0, 1.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn compaction_keeps_referenced_rows_and_renumbers() {
        let mut t = ObsTable::new(1);
        for x in 0..10 {
            t.intern(&[x as f32]);
        }
        let mut ids = vec![7u32, 3, 7, 9];
        t.compact(ids.iter_mut());
        assert_eq!(ids, vec![0, 1, 0, 2]);
        assert_eq!(t.len(), 3);
        assert_eq!(t.get(0), &[7.0]);
        assert_eq!(t.get(2), &[9.0]);
        // The index follows the new ids.
        assert_eq!(t.intern(&[3.0]), 1);
        assert_eq!(t.intern(&[4.0]), 3);
    }

    #[test]
    fn bytes_round_trip_and_reject_garbage() {
        let mut t = ObsTable::new(3);
        t.intern(&[0.5, -1.0, 2.0]);
        t.intern(&[0.0, 0.0, 1.0]);
        let mut bytes = Vec::new();
        t.to_bytes(&mut bytes);
        bytes.extend_from_slice(b"rest");
        let (back, rest) = ObsTable::from_bytes(&bytes).unwrap();
        assert_eq!(back, t);
        assert_eq!(rest, b"rest");
        assert!(ObsTable::from_bytes(&bytes[..20]).is_none());
        let mut huge = bytes.clone();
        huge[8..16].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(ObsTable::from_bytes(&huge).is_none());
    }
}
