//! The GPU context: instance, adapter, device and queue, with device errors captured.
//!
//! wgpu's default uncaptured-error handler panics; [`Gpu`] installs its own, which records the
//! error so that the next operation returns it as [`Error::Render`]. Resource creation runs
//! inside error scopes ([`Gpu::scoped`]) so that a failure names the step that caused it.

use std::sync::{Arc, Mutex};

use crate::error::{DeviceFailure, Error, Result};

/// What to install when no adapter is found.
pub const INSTALL_HINT: &str = "install a Vulkan driver: on Debian/Ubuntu `apt-get install \
mesa-vulkan-drivers libvulkan1` (Mesa's software Vulkan, lavapipe, works without a GPU)";

/// An open GPU device (a real GPU or Mesa's lavapipe), shareable between renderers.
///
/// Cloning is cheap (the handles are reference-counted).
#[derive(Clone)]
pub struct Gpu {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    errors: Arc<Mutex<Vec<Recorded>>>,
}

/// An error the device reported outside a scope, and the [`DeviceFailure`] it is, if any.
type Recorded = (Option<DeviceFailure>, String);

/// The [`DeviceFailure`] a wgpu error is, if any.
fn failure_of(e: &wgpu::Error) -> Option<DeviceFailure> {
    matches!(e, wgpu::Error::OutOfMemory { .. }).then_some(DeviceFailure::OutOfMemory)
}

/// One error of `kind` (a [`Error::Device`]) or else a [`Error::Render`].
fn device_error(kind: Option<DeviceFailure>, message: String) -> Error {
    match kind {
        Some(kind) => Error::Device { kind, message },
        None => Error::Render(message),
    }
}

impl std::fmt::Debug for Gpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gpu")
            .field("adapter", &self.info.name)
            .field("backend", &self.info.backend)
            .finish()
    }
}

/// Parses a backend list as `WGPU_BACKEND` spells it (`vulkan`, `gl`, `metal`, `dx12`,
/// comma-separated). `None` when nothing in it is a known backend.
pub fn parse_backends(list: &str) -> Option<wgpu::Backends> {
    let b = wgpu::Backends::from_comma_list(list);
    (!b.is_empty()).then_some(b)
}

/// Whether `XDG_RUNTIME_DIR` names a usable directory (an absolute path), as Wayland
/// clients require.
fn runtime_dir_is_valid(value: Option<&std::ffi::OsStr>) -> bool {
    value.is_some_and(|v| std::path::Path::new(v).is_absolute())
}

/// Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` connects to a Wayland display
/// while the adapters are enumerated, and without a Wayland session (no valid
/// `XDG_RUNTIME_DIR`: a server, a container, CI) libwayland prints
/// `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` on standard error for
/// every enumeration, into the output of every program that links us. Without a session the
/// layer has nothing to choose by but the device order, which wgpu's own adapter choice
/// replaces; so then, unless the user set `NODEVICE_SELECT` or `MESA_VK_DEVICE_SELECT`
/// themselves, this sets `NODEVICE_SELECT=1` (the layer's own off switch, read by the Vulkan
/// loader) once, before the first instance is made.
fn quiet_device_select_layer() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let session = runtime_dir_is_valid(std::env::var_os("XDG_RUNTIME_DIR").as_deref());
        let chosen = std::env::var_os("NODEVICE_SELECT").is_some()
            || std::env::var_os("MESA_VK_DEVICE_SELECT").is_some();
        if !session && !chosen {
            std::env::set_var("NODEVICE_SELECT", "1");
        }
    });
}

impl Gpu {
    /// Opens the default adapter: the backends named in `WGPU_BACKEND`, else Vulkan (which
    /// includes lavapipe). Fails with [`Error::Render`] saying what to install when there is none.
    pub fn new() -> Result<Gpu> {
        let backends = match std::env::var("WGPU_BACKEND") {
            Ok(list) => parse_backends(&list).ok_or_else(|| {
                Error::Render(format!(
                    "WGPU_BACKEND=`{list}` names no backend (try `vulkan`)"
                ))
            })?,
            Err(_) => wgpu::Backends::VULKAN,
        };
        Gpu::with_backends(backends)
    }

    /// Opens an adapter from `backends` only. This build has the Vulkan backend; any other
    /// set finds no adapter.
    pub fn with_backends(backends: wgpu::Backends) -> Result<Gpu> {
        quiet_device_select_layer();
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        desc.flags = wgpu::InstanceFlags::from_build_config().with_env();
        let instance = wgpu::Instance::new(desc);
        let adapter =
            pollster::block_on(
                instance.request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::from_env()
                        .unwrap_or(wgpu::PowerPreference::HighPerformance),
                    ..Default::default()
                }),
            )
            .map_err(|e| Error::Device {
                kind: DeviceFailure::NoAdapter,
                message: format!(
                    "no graphics adapter for backends {backends:?} ({e}); {INSTALL_HINT}"
                ),
            })?;
        let info = adapter.get_info();
        let limits = wgpu::Limits::default().using_resolution(adapter.limits());
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("talkinghead"),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| {
            Error::Render(format!(
                "adapter `{}` ({:?}) refused a device: {e}",
                info.name, info.backend
            ))
        })?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&errors);
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push((failure_of(&e), e.to_string()));
            }
        }));
        let lost = Arc::clone(&errors);
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut v) = lost.lock() {
                v.push((
                    Some(DeviceFailure::Lost),
                    format!("device lost ({reason:?}): {message}"),
                ));
            }
        });
        Ok(Gpu {
            device,
            queue,
            info,
            errors,
        })
    }

    /// The adapter's name (`llvmpipe (LLVM 15.0.6, 256 bits)` on lavapipe).
    pub fn adapter_name(&self) -> &str {
        &self.info.name
    }

    /// Whether the adapter is a software rasterizer on the CPU (lavapipe/llvmpipe).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Samples per pixel for video when the user does not choose: 4× multisampling on a GPU,
    /// 1 on a software rasterizer, where 4× costs three times as much and keeps `say` slower
    /// than real time on two cores.
    pub fn default_video_samples(&self) -> u32 {
        if self.is_software() {
            1
        } else {
            4
        }
    }

    /// The adapter's backend and driver, for reports (`Vulkan, llvmpipe, Mesa 22.3.6`).
    pub fn adapter_summary(&self) -> String {
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            self.info.name,
            self.info.backend,
            self.info.device_type,
            self.info.driver,
            self.info.driver_info
        )
    }

    /// Runs `f` inside validation and out-of-memory error scopes; an error becomes
    /// [`Error::Render`] naming `what`.
    pub fn scoped<T>(&self, what: &str, f: impl FnOnce(&wgpu::Device) -> T) -> Result<T> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = f(&self.device);
        let v = pollster::block_on(validation.pop());
        let o = pollster::block_on(oom.pop());
        match v.or(o) {
            Some(e) => Err(device_error(failure_of(&e), format!("{what}: {e}"))),
            None => Ok(value),
        }
    }

    /// Returns (and clears) the errors the uncaptured-error handler recorded since the last
    /// check, as one error naming `what`: [`Error::Device`] when one of them was a lost
    /// device (which is kept, so that every later check fails too) or out of memory, else
    /// [`Error::Render`].
    pub fn check(&self, what: &str) -> Result<()> {
        let mut v = match self.errors.lock() {
            Ok(v) => v,
            Err(p) => p.into_inner(),
        };
        if v.is_empty() {
            return Ok(());
        }
        let msg = v
            .iter()
            .map(|(_, m)| m.as_str())
            .collect::<Vec<_>>()
            .join("; ");
        let kind = [DeviceFailure::Lost, DeviceFailure::OutOfMemory]
            .into_iter()
            .find(|k| v.iter().any(|(f, _)| *f == Some(*k)));
        v.retain(|(f, _)| *f == Some(DeviceFailure::Lost));
        Err(device_error(kind, format!("{what}: {msg}")))
    }

    /// Blocks until the device has finished `submission` (or all work, for `None`).
    pub(crate) fn wait(&self, submission: Option<wgpu::SubmissionIndex>) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: submission,
                timeout: None,
            })
            .map_err(|e| Error::Render(format!("waiting for the device: {e}")))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_backend_that_is_not_built_in_gives_the_install_hint() {
        let e = Gpu::with_backends(wgpu::Backends::METAL).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("mesa-vulkan-drivers"), "{msg}");
        assert!(matches!(
            e,
            Error::Device {
                kind: DeviceFailure::NoAdapter,
                ..
            }
        ));
    }

    fn bad_buffer(dev: &wgpu::Device) -> wgpu::Buffer {
        // MAP_READ may only be combined with COPY_DST: a validation error.
        dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("invalid on purpose"),
            size: 16,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::VERTEX,
            mapped_at_creation: false,
        })
    }

    #[test]
    fn device_errors_become_errors_not_panics() {
        let gpu = Gpu::new().expect("a Vulkan adapter (lavapipe) for the render tests");
        let e = gpu.scoped("making a buffer", bad_buffer).unwrap_err();
        assert!(e.to_string().contains("making a buffer"), "{e}");
        // Outside a scope the error reaches our handler (wgpu's default would panic).
        let _b = bad_buffer(&gpu.device);
        let e = gpu.check("after a bad buffer").unwrap_err();
        assert!(matches!(e, Error::Render(_)), "{e}");
        assert!(gpu.check("again").is_ok(), "errors are reported once");
    }

    #[test]
    fn a_lost_device_is_a_device_error_on_every_check() {
        let gpu = Gpu::new().expect("a Vulkan adapter (lavapipe) for the render tests");
        gpu.device.destroy();
        let _ = gpu.wait(None);
        for _ in 0..2 {
            let e = gpu.check("after destroy").unwrap_err();
            assert!(
                matches!(
                    e,
                    Error::Device {
                        kind: DeviceFailure::Lost,
                        ..
                    }
                ),
                "{e:?}"
            );
        }
    }

    #[test]
    fn only_an_absolute_runtime_dir_counts_as_a_session() {
        use std::ffi::OsStr;
        assert!(runtime_dir_is_valid(Some(OsStr::new("/run/user/1000"))));
        assert!(!runtime_dir_is_valid(Some(OsStr::new("run/user"))));
        assert!(!runtime_dir_is_valid(Some(OsStr::new(""))));
        assert!(!runtime_dir_is_valid(None));
    }

    #[test]
    fn backend_lists_parse() {
        assert_eq!(parse_backends("vulkan"), Some(wgpu::Backends::VULKAN));
        assert_eq!(parse_backends("nonsense"), None);
    }
}
