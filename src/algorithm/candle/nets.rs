//! The networks as candle-nn modules: each parameter a [`Var`] (what autograd differentiates
//! and Adam steps in place), each layer a [`Linear`] over those variables.
//!
//! A network has two sets of layers over the same storage: `trained`, through which a loss's
//! gradient reaches the variables, and `frozen`, over detached views, through which a loss reads
//! the network (the policy loss reads Q and R on its own actions) and reaches only the inputs.
//! That is what lets one backward pass of the summed losses give every network the gradient of
//! its own loss alone.

use super::super::matrix::Matrix;
use super::super::nets::Mlp;
use candle_core::{Device, Result, Tensor, Var};
use candle_nn::{Linear, Module};

pub struct CandleMlp {
    name: String,
    /// In [`Mlp::params`] order, with the native shapes: weights (n_in, n_out), biases (1, n_out);
    /// named as [`Mlp::param_names`] names them.
    vars: Vec<Var>,
    var_names: Vec<String>,
    trained: Layers,
    frozen: Layers,
}

/// The first layer's one linear map per input (their sum takes the layer's bias once), then
/// the other layers, ReLU between them.
struct Layers {
    inputs: Vec<Linear>,
    rest: Vec<Linear>,
}

impl CandleMlp {
    /// A copy of `mlp` on `device`.
    pub fn from_mlp(mlp: &Mlp, device: &Device) -> Result<Self> {
        let vars = mlp
            .params()
            .iter()
            .map(|p| Var::from_tensor(&to_tensor(p, device)?))
            .collect::<Result<Vec<_>>>()?;
        let tensors: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
        let detached: Vec<Tensor> = tensors.iter().map(Tensor::detach).collect();
        let inputs = mlp.input_count();
        Ok(Self {
            name: mlp.name().to_string(),
            var_names: mlp.param_names(),
            trained: Layers::over(&tensors, inputs)?,
            frozen: Layers::over(&detached, inputs)?,
            vars,
        })
    }

    /// The native network with this one's current values.
    pub fn to_mlp(&self) -> Result<Mlp> {
        let params = self
            .vars
            .iter()
            .map(|v| to_matrix(v.as_tensor()))
            .collect::<Result<Vec<_>>>()?;
        Ok(Mlp::from_params(
            &self.name,
            self.trained.inputs.len(),
            params,
        ))
    }

    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    pub fn var_names(&self) -> &[String] {
        &self.var_names
    }

    /// The output for a batch, differentiable in the parameters.
    pub fn forward(&self, inputs: &[&Tensor]) -> Result<Tensor> {
        self.trained.forward(inputs)
    }

    /// The output for a batch, differentiable in the inputs only.
    pub fn forward_frozen(&self, inputs: &[&Tensor]) -> Result<Tensor> {
        self.frozen.forward(inputs)
    }
}

impl Layers {
    /// Layers over `params` in [`Mlp::params`] order. candle-nn's `Linear` holds its weight as
    /// (n_out, n_in) and multiplies by its transpose: it gets the transposed view of each
    /// (n_in, n_out) parameter, so the product runs on the parameter as stored.
    fn over(params: &[Tensor], inputs: usize) -> Result<Self> {
        let layers = (params.len() + 1 - inputs) / 2;
        let weights = &params[..inputs + layers - 1];
        let biases = &params[inputs + layers - 1..];
        let input_layers = weights[..inputs]
            .iter()
            .enumerate()
            .map(|(i, w)| Ok(Linear::new(w.t()?, (i == 0).then(|| biases[0].clone()))))
            .collect::<Result<Vec<_>>>()?;
        let rest = weights[inputs..]
            .iter()
            .zip(&biases[1..])
            .map(|(w, b)| Ok(Linear::new(w.t()?, Some(b.clone()))))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            inputs: input_layers,
            rest,
        })
    }

    fn forward(&self, inputs: &[&Tensor]) -> Result<Tensor> {
        assert_eq!(inputs.len(), self.inputs.len(), "one tensor per input");
        let mut x = self.inputs[0].forward(inputs[0])?;
        for (layer, input) in self.inputs.iter().zip(inputs).skip(1) {
            x = (x + layer.forward(input)?)?;
        }
        for layer in &self.rest {
            x = layer.forward(&x.relu()?)?;
        }
        Ok(x)
    }
}

pub fn to_tensor(m: &Matrix, device: &Device) -> Result<Tensor> {
    Tensor::from_slice(m.data(), (m.rows(), m.cols()), device)
}

pub fn to_matrix(t: &Tensor) -> Result<Matrix> {
    let (rows, cols) = t.dims2()?;
    Ok(Matrix::from_vec(
        rows,
        cols,
        t.flatten_all()?.to_vec1::<f32>()?,
    ))
}
