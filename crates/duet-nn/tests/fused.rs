//! The fused kernels against candle's compositions on whole networks: a training rollout's
//! losses and every parameter's gradient on a small model, and the shipped sparring model's
//! inference. A test binary of its own, since `fused::set_enabled` switches the kernels for
//! the whole process.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

mod support;

use std::collections::BTreeMap;

use candle_core::Device;
use duet_data::rng::SplitMix64;
use duet_nn::batch::make_batch;
use duet_nn::infer::Inbetweener;
use duet_nn::normalise::Normaliser;
use duet_nn::train::{Free, Objective, rollout};
use duet_nn::{Model, TrainConfig, fused};

/// Largest absolute difference between two equally long lists, over the larger magnitude.
fn relative_gap(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    let scale = a.iter().chain(b).fold(1e-6f32, |m, v| m.max(v.abs()));
    let gap = a.iter().zip(b).fold(0f32, |m, (x, y)| m.max((x - y).abs()));
    gap / scale
}

#[test]
fn the_fused_kernels_train_and_run_a_network_as_the_compositions_do() {
    let (dataset, windows, config) = support::fixture("fused");
    let model = Model::new(&config, &Device::Cpu).unwrap();
    let meta = support::meta(&dataset, &windows, &config);
    let norm = Normaliser::new(&meta.stats, config.joints, &Device::Cpu).unwrap();
    let batch = make_batch(&windows, &[0, 1, 2, 3], &norm, &Device::Cpu).unwrap();
    let objective = Objective::new(&meta, &TrainConfig::default()).unwrap();

    // The training objective on the same weights, once with each: the losses and the
    // gradient of every generator parameter.
    let losses_and_gradients = |on: bool| {
        fused::set_enabled(on);
        let how = Free {
            steps: 3,
            sampling: 1.0,
            train: false,
            prior_only: false,
        };
        let mut rng = SplitMix64::new(5);
        let out = rollout(&model, &batch, &norm, &objective, how, &mut rng).unwrap();
        let terms = [out.mse, out.coarse, out.drawn.unwrap(), out.foot.unwrap()];
        let losses: Vec<f32> = terms.iter().map(|t| t.to_scalar().unwrap()).collect();
        let total = terms
            .iter()
            .skip(1)
            .fold(terms[0].clone(), |sum, t| (sum + t).unwrap());
        let grads = total.backward().unwrap();
        let gradients: BTreeMap<String, Vec<f32>> = model.vars[0]
            .data()
            .lock()
            .unwrap()
            .iter()
            .filter_map(|(name, var)| {
                // (The latent's variance is not used without sampling: no gradient either way.)
                let g = grads.get(var.as_tensor())?;
                Some((name.clone(), g.flatten_all().unwrap().to_vec1().unwrap()))
            })
            .collect();
        (losses, gradients)
    };
    let (fused_losses, fused_grads) = losses_and_gradients(true);
    let (composed_losses, composed_grads) = losses_and_gradients(false);
    assert!(
        relative_gap(&fused_losses, &composed_losses) < 1e-4,
        "losses {fused_losses:?} against {composed_losses:?}"
    );
    assert!(fused_grads.len() > 20, "{} gradients", fused_grads.len());
    assert!(fused_grads.keys().eq(composed_grads.keys()));
    for (name, g) in &fused_grads {
        let gap = relative_gap(g, &composed_grads[name]);
        assert!(
            gap < 1e-3,
            "{name}: gradients differ by {gap} of their size"
        );
    }

    // The shipped sparring model in-betweens the same frames either way.
    let shipped = Inbetweener::load(&support::repo().join("models/sparring.safetensors")).unwrap();
    let (wa, wb) = (
        support::world_history(&dataset, 0),
        support::world_history(&dataset, 1),
    );
    let chunk = |on: bool| -> Vec<f32> {
        fused::set_enabled(on);
        let out = shipped
            .step([&wa[..20], &wb[..20]], [&wa[70], &wb[70]], 50, None)
            .unwrap();
        out.iter()
            .flatten()
            .flatten()
            .flat_map(|f| f.to_array())
            .collect()
    };
    let (a, b) = (chunk(true), chunk(false));
    fused::set_enabled(true);
    assert_eq!(a.len(), 2 * 10 * shipped.meta().config.joints * 9);
    let gap = relative_gap(&a, &b);
    assert!(gap < 1e-4, "the shipped model's chunk differs by {gap}");
}
