// The grid mode's block costs, one invocation per block and disparity: the per-pixel cost
// (`pixel.wgsl`) summed over the block's pixels, `blocks[by][bx][k]`, as stereo's
// `aggregate::grid` (and `reference::grid`): blocks of `block x block` pixels from the
// top-left corner, partial at the right and bottom edges (summed over the pixels they
// have); a block whose left column is `x0` searches only `dmin + k <= x0`, so the right
// block stays inside the right image, else UNSEARCHED (never read by `select.wgsl`, which
// stops at the last searched disparity). Sums are exact in `u32` (see `pixel.wgsl`), so
// the order of the additions does not matter.

@group(0) @binding(0) var<uniform> P: Params;
// (Bindings 1 and 2, the pixels and the census codes, and `pixel_cost`: `pixel.wgsl`.)
@group(0) @binding(3) var<storage, read_write> blocks: array<u32>;

const UNSEARCHED: u32 = 0xffffffffu;

@compute @workgroup_size(8, 8, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let bx = id.x;
    let by = id.y;
    let k = id.z;
    if (bx >= P.blocks_w || by >= P.blocks_h || k >= P.ndisp) {
        return;
    }
    let n = P.block;
    let at = (by * P.blocks_w + bx) * P.ndisp + k;
    let x0 = bx * n;
    let d = P.dmin + k;
    if (d > x0) {
        blocks[at] = UNSEARCHED;
        return;
    }
    let x1 = min(x0 + n, P.width);
    let y0 = by * n;
    let y1 = min(y0 + n, P.height);
    var c = 0u;
    for (var y = y0; y < y1; y++) {
        for (var x = x0; x < x1; x++) {
            c += pixel_cost(x, x - d, y);
        }
    }
    blocks[at] = c;
}
