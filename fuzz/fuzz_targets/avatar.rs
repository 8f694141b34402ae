//! The glTF/VRM avatar import and the texture decoders: nothing may panic, and an import that
//! succeeds gives a valid model. The first byte picks the input: a glTF/GLB file or an image.
#![no_main]

use libfuzzer_sys::fuzz_target;
use talkinghead::model::import::{
    image::decode_image, import_gltf, BlendshapeMapping, ImportOptions,
};

fuzz_target!(|data: &[u8]| {
    let Some((&sel, body)) = data.split_first() else {
        return;
    };
    if sel % 2 == 0 {
        if let Ok(t) = decode_image(body, "fuzz") {
            assert_eq!(t.rgba.len(), t.width as usize * t.height as usize * 4);
        }
        return;
    }
    static MAP: std::sync::OnceLock<BlendshapeMapping> = std::sync::OnceLock::new();
    let mapping = MAP.get_or_init(BlendshapeMapping::arkit);
    if let Ok((model, _)) = import_gltf(body, "fuzz.glb", None, mapping, &ImportOptions::gltf()) {
        model.validate().unwrap();
    }
});
