//! The compute backend, chosen only here, by cargo feature: `flex` (default, pure-Rust CPU),
//! `ndarray`, `wgpu`, `cuda`. With several enabled, the first of cuda, wgpu, flex, ndarray wins
//! unless `MORL_BACKEND` names one.

use burn::tensor::Device;

/// The backends compiled into this binary, most preferred first.
pub fn available() -> Vec<&'static str> {
    let mut v = Vec::new();
    if cfg!(feature = "cuda") {
        v.push("cuda");
    }
    if cfg!(feature = "wgpu") {
        v.push("wgpu");
    }
    if cfg!(feature = "flex") {
        v.push("flex");
    }
    if cfg!(feature = "ndarray") {
        v.push("ndarray");
    }
    v
}

/// The device to run on, and its name.
pub fn device() -> Result<(Device, &'static str), String> {
    let avail = available();
    let wanted = std::env::var("MORL_BACKEND").ok();
    let name = match wanted.as_deref() {
        Some(w) => avail.iter().copied().find(|a| *a == w).ok_or_else(|| {
            format!(
                "MORL_BACKEND={w} is not compiled in (available: {})",
                avail.join(", ")
            )
        })?,
        None => *avail
            .first()
            .ok_or("no backend compiled in: build with --features flex (or ndarray, wgpu, cuda)")?,
    };
    Ok((make(name), name))
}

#[allow(unreachable_code, deprecated)]
fn make(name: &str) -> Device {
    match name {
        #[cfg(feature = "cuda")]
        "cuda" => Device::cuda(0),
        #[cfg(feature = "wgpu")]
        "wgpu" => Device::wgpu(burn::tensor::DeviceKind::DefaultDevice),
        #[cfg(feature = "ndarray")]
        "ndarray" => Device::ndarray(),
        #[cfg(feature = "flex")]
        _ => Device::flex(),
        #[cfg(not(feature = "flex"))]
        _ => unreachable!("only compiled-in backends are named"),
    }
}
