//! Regression: an EMA made from a freshly initialised model switched gradients off for
//! the model itself. burn initialises parameters lazily and a clone shares the pending
//! initialisation, so `no_grad` on the EMA's copy reached the original: first the whole
//! loss was untracked ("requires a tracked autodiff tensor"), and with the parameters
//! materialised first, still no parameter received a gradient.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor};
use cgp_policy::train::{Ema, EmaConfig};
use cgp_policy::unet::ConditionalUnet1dConfig;

#[derive(Default)]
struct Count(usize);

impl ModuleVisitor for Count {
    fn visit_float<const D: usize>(&mut self, _: &Param<Tensor<D>>) {
        self.0 += 1;
    }
}

#[test]
fn every_parameter_gets_a_gradient_after_an_ema_is_made() {
    let device = Device::flex().autodiff();
    let net = ConditionalUnet1dConfig::new(2, 4)
        .with_step_embed_dim(8)
        .with_down_dims(vec![16, 32])
        .init(&device);
    let ema = Ema::new(&net, EmaConfig::default());
    let x = Tensor::<3>::ones([1, 8, 2], &device);
    let t = Tensor::<1>::from_floats([3.0], &device);
    let loss = net
        .forward(x.clone(), t.clone(), Tensor::<2>::ones([1, 4], &device))
        .mean();
    assert!(
        loss.is_tracked(),
        "the loss of the trained model must carry a graph"
    );
    let grads = GradientsParams::from_grads(loss.backward(), &net);
    let mut count = Count::default();
    net.visit(&mut count);
    assert_eq!(
        grads.len(),
        count.0,
        "every parameter of the model gets a gradient"
    );
    let ema_loss = ema
        .model
        .forward(x, t, Tensor::<2>::ones([1, 4], &device))
        .mean();
    assert!(!ema_loss.is_tracked(), "the EMA copy stays out of autodiff");
}

#[derive(Default)]
struct Bits(Vec<u32>);

impl ModuleVisitor for Bits {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let v = param.val().into_data().try_to_vec::<f32>().expect("f32");
        self.0.extend(v.iter().map(|x| x.to_bits()));
    }
}

fn bits(m: &impl Module) -> Vec<u32> {
    let mut b = Bits::default();
    m.visit(&mut b);
    b.0
}

#[test]
fn updating_the_ema_leaves_the_trained_model_alone() {
    let device = Device::flex().autodiff();
    let mut net = ConditionalUnet1dConfig::new(2, 4)
        .with_step_embed_dim(8)
        .with_down_dims(vec![16, 32])
        .init(&device);
    let mut ema = Ema::new(&net, EmaConfig::default());
    let mut optim = burn::optim::AdamWConfig::new().init();
    for step in 0..4 {
        let x = Tensor::<3>::ones([1, 8, 2], &device);
        let t = Tensor::<1>::from_floats([3.0], &device);
        let loss = net.forward(x, t, Tensor::<2>::ones([1, 4], &device)).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(1e-2, net, grads);
        let before = bits(&net);
        ema.update(&net).expect("same structure");
        assert_eq!(
            bits(&net),
            before,
            "the EMA update changed the trained model"
        );
        // diffusion_policy's decay is 0 for the first two updates (copies), then it lags
        if step >= 2 {
            assert_ne!(bits(&ema.model), before, "the EMA lags the model");
        }
    }
}
