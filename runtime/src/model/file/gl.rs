//! The numeric codes glTF 2.0 borrows from OpenGL, for the model file's writer and reader
//! (glTF 2.0 specification, §5.1 `accessor.componentType` and §5.11 `bufferView.target`).

/// `componentType` of signed bytes.
pub const BYTE: u32 = 5120;
/// `componentType` of unsigned bytes.
pub const UNSIGNED_BYTE: u32 = 5121;
/// `componentType` of signed 16-bit integers.
pub const SHORT: u32 = 5122;
/// `componentType` of unsigned 16-bit integers.
pub const UNSIGNED_SHORT: u32 = 5123;
/// `componentType` of unsigned 32-bit integers.
pub const UNSIGNED_INT: u32 = 5125;
/// `componentType` of 32-bit floats.
pub const FLOAT: u32 = 5126;
/// `bufferView.target` of vertex attributes.
pub const ARRAY_BUFFER: u32 = 34962;
/// `bufferView.target` of vertex indices.
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;
