//! Fully connected ReLU networks as the authors built them: Glorot-uniform weights, zero biases,
//! and for two-input networks (obs, action) a first layer made of one weight matrix per input,
//! each initialised with its own fan-in, plus one bias.
//!
//! Forward and backward passes are written out: a forward pass keeps what backward needs (a
//! [`Trace`]), and backward turns dL/d output into parameter gradients and, when asked, dL/d
//! input. That lets one forward pass of a network serve several losses, each taking the
//! gradients it needs (the ratio network trained by its loss while the policy loss reads its
//! gradient with respect to the action), with no generic autograd bookkeeping.

use super::matrix::{Matrix, matmul, matmul_into};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone)]
pub struct Mlp {
    name: String,
    inputs: usize,
    layers: usize,
    /// In [`Mlp::param_names`] order: first-layer weights (one (n_input, width) matrix per
    /// input), then the other layers' weights, then one (1, width) bias per layer.
    params: Vec<Matrix>,
}

/// What a forward pass keeps for backward (its own copy of the inputs: they are small, and
/// passes then outlive whatever the inputs were computed in).
pub struct Trace {
    inputs: Vec<Matrix>,
    /// Each hidden layer's output after ReLU.
    hidden: Vec<Matrix>,
    pub output: Matrix,
}

impl Mlp {
    /// `inputs` are the sizes of the inputs concatenated at the first layer.
    pub fn new(
        name: &str,
        inputs: &[usize],
        hidden: &[usize],
        output: usize,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let widths: Vec<usize> = hidden.iter().copied().chain([output]).collect();
        let mut params: Vec<Matrix> = inputs.iter().map(|&n| glorot(n, widths[0], rng)).collect();
        params.extend(widths.windows(2).map(|w| glorot(w[0], w[1], rng)));
        params.extend(widths.iter().map(|&n| Matrix::zeros(1, n)));
        Self {
            name: name.to_string(),
            inputs: inputs.len(),
            layers: widths.len(),
            params,
        }
    }

    /// A network from its parameters in [`Mlp::params`] order (one trained elsewhere, brought
    /// back), the first `inputs` of them its first layer's input weights.
    pub(crate) fn from_params(name: &str, inputs: usize, params: Vec<Matrix>) -> Self {
        Self {
            name: name.to_string(),
            inputs,
            layers: (params.len() + 1 - inputs) / 2,
            params,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// How many inputs the first layer concatenates.
    pub fn input_count(&self) -> usize {
        self.inputs
    }

    /// Stable parameter names, `<net>.<layer>.weight[_<input>]` and `<net>.<layer>.bias`, in
    /// the order of [`Mlp::params`].
    pub fn param_names(&self) -> Vec<String> {
        let suffixes: &[&str] = if self.inputs == 2 {
            &["_obs", "_action"]
        } else {
            &[""]
        };
        let first = suffixes
            .iter()
            .map(|s| format!("{}.0.weight{s}", self.name));
        let rest = (1..self.layers).map(|l| format!("{}.{l}.weight", self.name));
        let biases = (0..self.layers).map(|l| format!("{}.{l}.bias", self.name));
        first.chain(rest).chain(biases).collect()
    }

    pub fn params(&self) -> &[Matrix] {
        &self.params
    }

    pub fn params_mut(&mut self) -> &mut [Matrix] {
        &mut self.params
    }

    /// Zeroed gradients, one per parameter.
    pub fn zero_grads(&self) -> Vec<Matrix> {
        self.params
            .iter()
            .map(|p| Matrix::zeros(p.rows(), p.cols()))
            .collect()
    }

    fn input_weight(&self, input: usize) -> &Matrix {
        &self.params[input]
    }

    /// Weights of layer `l` >= 1.
    fn weight_index(&self, l: usize) -> usize {
        self.inputs + l - 1
    }

    fn bias_index(&self, l: usize) -> usize {
        self.inputs + self.layers - 1 + l
    }

    /// The network's output for a batch; `inputs` match the sizes given at construction.
    pub fn forward(&self, inputs: &[&Matrix]) -> Trace {
        assert_eq!(
            inputs.len(),
            self.inputs,
            "{} takes {} inputs",
            self.name,
            self.inputs
        );
        let batch = inputs[0].rows();
        let mut x = self.params[self.bias_index(0)].repeat_row(batch);
        for (i, input) in inputs.iter().enumerate() {
            matmul_into(&mut x, input.view(), self.input_weight(i).view(), true);
        }
        let mut hidden = Vec::with_capacity(self.layers - 1);
        for l in 1..self.layers {
            x.data_mut().iter_mut().for_each(|v| *v = v.max(0.0));
            let mut next = self.params[self.bias_index(l)].repeat_row(batch);
            matmul_into(
                &mut next,
                x.view(),
                self.params[self.weight_index(l)].view(),
                true,
            );
            hidden.push(std::mem::replace(&mut x, next));
        }
        Trace {
            inputs: inputs.iter().map(|&m| m.clone()).collect(),
            hidden,
            output: x,
        }
    }

    /// Backpropagates `grad_output` (dL/d output of the pass in `trace`). Adds the parameter
    /// gradients into `grads` when given (a loss that reads a network without training it
    /// passes none) and returns dL/d input number `input_grad` when asked.
    pub fn backward(
        &self,
        trace: &Trace,
        grad_output: Matrix,
        mut grads: Option<&mut [Matrix]>,
        input_grad: Option<usize>,
    ) -> Option<Matrix> {
        let mut g = grad_output;
        for l in (1..self.layers).rev() {
            let h = &trace.hidden[l - 1];
            if let Some(grads) = grads.as_deref_mut() {
                matmul_into(&mut grads[self.weight_index(l)], h.t(), g.view(), true);
                g.add_column_sums_to(&mut grads[self.bias_index(l)]);
            }
            let mut gh = matmul(g.view(), self.params[self.weight_index(l)].t());
            // ReLU passes gradient where its output was positive (a select, not a branch: the
            // sign pattern is random and mispredictions would cost more than the matmuls).
            for (d, &v) in gh.data_mut().iter_mut().zip(h.data()) {
                *d = if v > 0.0 { *d } else { 0.0 };
            }
            g = gh;
        }
        if let Some(grads) = grads {
            for (i, input) in trace.inputs.iter().enumerate() {
                matmul_into(&mut grads[i], input.t(), g.view(), true);
            }
            g.add_column_sums_to(&mut grads[self.bias_index(0)]);
        }
        input_grad.map(|i| matmul(g.view(), self.input_weight(i).t()))
    }
}

/// Glorot (Xavier) uniform: U(-l, l) with l = sqrt(6 / (fan_in + fan_out)), from our own RNG.
fn glorot(fan_in: usize, fan_out: usize, rng: &mut ChaCha8Rng) -> Matrix {
    let limit = (6.0 / (fan_in + fan_out) as f64).sqrt() as f32;
    Matrix::from_vec(
        fan_in,
        fan_out,
        (0..fan_in * fan_out)
            .map(|_| rng.random_range(-limit..limit))
            .collect(),
    )
}

/// target <- (1 - tau) target + tau source, element-wise.
pub fn ema_update(target: &mut Mlp, source: &Mlp, tau: f64) {
    let (keep, take) = ((1.0 - tau) as f32, tau as f32);
    for (t, s) in target.params.iter_mut().zip(&source.params) {
        for (t, &s) in t.data_mut().iter_mut().zip(s.data()) {
            *t = keep * *t + take * s;
        }
    }
}
