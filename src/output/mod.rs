//! Image output (temporary stub until the output branch lands).
use crate::Result;
use std::path::Path;

pub struct Channel { pub name: String, pub data: Vec<f32> }
pub enum AttrValue { Text(String), F32(f32), F64(f64), I32(i32) }
pub struct Image { pub width: usize, pub height: usize, pub channels: Vec<Channel>, pub attributes: Vec<(String, AttrValue)> }
pub struct DiffStats { pub rmse: f64, pub psnr: f64, pub max_abs: f64, pub pixels: usize }
pub fn write_exr(_path: &Path, _image: &Image) -> Result<()> { todo!() }
pub fn read_exr(_path: &Path) -> Result<Image> { todo!() }
pub fn write_png_preview(_path: &Path, _image: &Image) -> Result<()> { todo!() }
pub fn diff(_a: &Image, _b: &Image) -> Result<DiffStats> { todo!() }
