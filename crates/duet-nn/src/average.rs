//! An exponential moving average of a network's weights (Polyak averaging).
//!
//! Training takes small, noisy steps (batches of 16 windows); the average over the last
//! `1 / (1 - decay)` steps generalises better than the last step's weights. It is kept beside
//! the weights being trained and swapped in only to be scored or saved.

use candle_core::{Result, Tensor, Var};

/// The running average of some variables, in the order they were given.
#[derive(Debug)]
pub struct WeightAverage {
    decay: f64,
    vars: Vec<Var>,
    average: Vec<Tensor>,
}

impl WeightAverage {
    /// Starts the average at the variables' current values.
    pub fn new(vars: Vec<Var>, decay: f64) -> Result<Self> {
        let average = vars
            .iter()
            .map(|v| v.as_detached_tensor().copy())
            .collect::<Result<_>>()?;
        Ok(Self {
            decay,
            vars,
            average,
        })
    }

    /// Moves the average towards the variables' current values by `1 - decay`.
    pub fn update(&mut self) -> Result<()> {
        for (avg, var) in self.average.iter_mut().zip(&self.vars) {
            let current = var.as_detached_tensor();
            *avg = ((&*avg * self.decay)? + (current * (1.0 - self.decay))?)?;
        }
        Ok(())
    }

    /// Runs `f` with the averaged weights in the variables, then puts the trained ones back
    /// (also when `f` fails).
    pub fn with_average<T, E: From<candle_core::Error>>(
        &self,
        f: impl FnOnce() -> std::result::Result<T, E>,
    ) -> std::result::Result<T, E> {
        let trained = self
            .vars
            .iter()
            .map(|v| v.as_detached_tensor().copy())
            .collect::<Result<Vec<_>>>()?;
        for (var, avg) in self.vars.iter().zip(&self.average) {
            var.set(avg)?;
        }
        let out = f();
        for (var, value) in self.vars.iter().zip(&trained) {
            var.set(value)?;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn value(t: &Tensor) -> f32 {
        t.to_scalar::<f32>().unwrap()
    }

    #[test]
    fn the_average_trails_the_weights_and_is_only_lent_to_the_closure() {
        let var = Var::new(0f32, &Device::Cpu).unwrap();
        let mut avg = WeightAverage::new(vec![var.clone()], 0.5).unwrap();
        for x in [4f32, 4.0] {
            var.set(&Tensor::new(x, &Device::Cpu).unwrap()).unwrap();
            avg.update().unwrap();
        }
        // 0 -> 2 -> 3: half way towards 4 each step.
        let seen = avg
            .with_average(|| Ok::<_, candle_core::Error>(value(var.as_tensor())))
            .unwrap();
        assert_eq!(seen, 3.0);
        assert_eq!(value(var.as_tensor()), 4.0, "trained weights restored");
        let failed: std::result::Result<(), candle_core::Error> =
            avg.with_average(|| Err(candle_core::Error::Msg("scoring failed".into())));
        assert!(failed.is_err());
        assert_eq!(value(var.as_tensor()), 4.0, "restored after a failure too");
    }
}
