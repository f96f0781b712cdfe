//! TEMPORARY stub; replaced on merge.
use crate::math::Rgb;
use glam::Vec2;
#[derive(Clone, Debug)]
pub enum Texture { Constant(Rgb) }
impl Texture {
    pub fn eval(&self, _uv: Vec2) -> Rgb { match self { Texture::Constant(c) => *c } }
}
