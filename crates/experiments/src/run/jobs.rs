//! A job's rows as its saved state and done marker hold them: one line each, every float as its
//! exact bit pattern, so that a resumed run's rows equal an uninterrupted run's. The files
//! themselves (their names, identity and checksum) are the run folder's:
//! [`crate::run::folder::JobDir`].

use agent::score::record::EvalRecord;

use crate::results::metrics::Row;

/// A job's row type, written exactly (floats by bit pattern) so a resumed run's rows equal an
/// uninterrupted run's.
pub trait Durable: Sized {
    /// One line (no newline) holding the row exactly.
    fn encode(&self) -> String;
    /// The row of a line written by [`Durable::encode`], `None` if malformed.
    fn decode(line: &str) -> Option<Self>;
}

fn bits(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

fn float(s: &str) -> Option<f64> {
    u64::from_str_radix(s, 16).ok().map(f64::from_bits)
}

impl Durable for EvalRecord {
    fn encode(&self) -> String {
        let floats = [
            self.sampled,
            self.exact,
            self.normalised,
            self.optimum,
            self.random,
        ];
        let mut line = format!("{}", self.step);
        for x in floats {
            line.push('\t');
            line.push_str(&bits(x));
        }
        line.push('\t');
        line.push_str(&self.spec);
        line
    }

    fn decode(line: &str) -> Option<Self> {
        let mut f = line.splitn(7, '\t');
        let step = f.next()?.parse().ok()?;
        let mut v = [0.0; 5];
        for x in &mut v {
            *x = float(f.next()?)?;
        }
        let spec = f.next()?.to_string();
        let [sampled, exact, normalised, optimum, random] = v;
        Some(EvalRecord {
            step,
            spec,
            sampled,
            exact,
            normalised,
            optimum,
            random,
        })
    }
}

impl Durable for Row {
    fn encode(&self) -> String {
        format!("{}\t{}\t{}", self.agent, self.seed, self.rec.encode())
    }

    fn decode(line: &str) -> Option<Self> {
        let mut f = line.splitn(3, '\t');
        let agent = f.next()?.to_string();
        let seed = f.next()?.parse().ok()?;
        let rec = EvalRecord::decode(f.next()?)?;
        Some(Row { agent, seed, rec })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_bit_for_bit() {
        let row = Row {
            agent: "baseline".into(),
            seed: 7,
            rec: EvalRecord {
                step: 5000,
                spec: "o1 & !o2 | o3 >= .5".into(),
                sampled: f64::NAN,
                exact: 2.0 / 7.0,
                normalised: 2.0 / 21.0,
                optimum: 1.0 / 3.0,
                random: -0.0,
            },
        };
        let back = Row::decode(&row.encode()).unwrap();
        assert_eq!(back.encode(), row.encode());
        assert_eq!(back.rec.exact.to_bits(), row.rec.exact.to_bits());
        assert!(back.rec.sampled.is_nan());
        assert_eq!(back.rec.random.to_bits(), (-0.0f64).to_bits());
        assert!(Row::decode("baseline\tseven").is_none());
    }
}
