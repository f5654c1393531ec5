// The frame's geometry and settings, the same for every stage (prepended to each stage's
// source). All integers: the CPU matcher's arithmetic is integer up to the sub-pixel
// division, which the host does (see lib.rs), so every stage here can be bit-exact.
struct Params {
    width: u32,
    height: u32,
    // Disparities searched: `dmin .. dmin + ndisp`.
    ndisp: u32,
    dmin: u32,
    // The SGM window's radius (the cost is summed over a (2r+1)^2 window clipped to the image).
    radius: u32,
    // The census window's half sides.
    census_rx: u32,
    census_ry: u32,
    // Bits in a census code: the largest per-pixel cost.
    bits: u32,
    p1: u32,
    p2: u32,
    // Uniqueness percentage (0 = off).
    uniqueness: u32,
    // 0 none, 1 parabola, 2 equiangular.
    subpixel: u32,
    // 1 when the left-right check is on, with its tolerance in `lr_tol`.
    lr_on: u32,
    lr_tol: u32,
    // 1 when the texture threshold is on (see `texture_min`).
    texture_on: u32,
    // The per-pixel cost of the dense and grid modes (`pixel.wgsl`): 0 census, 1 SAD, 2 SSD
    // (unused by SGM, whose cost is census), on the x-Sobel prefilter where `sobel` is 1.
    cost: u32,
    sobel: u32,
    // The grid mode's block side (0 in the other modes) and its blocks across and down.
    block: u32,
    blocks_w: u32,
    blocks_h: u32,
}

// Costs in the SGM volume are normalised to 0..=SGM_MAX_COST (stereo's `SGM_MAX_COST`).
const SGM_MAX_COST: u32 = 63u;
