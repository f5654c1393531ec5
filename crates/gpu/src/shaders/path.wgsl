// One SGM path direction `(dx, dy)`, added into `total`. One workgroup per scan line: it
// walks the line from where it enters the image, its 64 invocations sharing the
// disparities (k = lane, lane + 64, ...), the previous pixel's `L_r` in workgroup memory and
// its minimum reduced with a workgroup atomic. For each pixel p and disparity k
//
//   L_r(p, k) = C(p, k) + min(L(p-r, k), L(p-r, k-1) + P1, L(p-r, k+1) + P1,
//                             min_i L(p-r, i) + P2) - min_i L(p-r, i)
//
// with L_r(p, k) = C(p, k) where p - r leaves the image: stereo's `reference_aggregate`.
// Each pixel is on exactly one line of a direction, so `total[...] +=` does not race.

struct Path {
    dx: i32,
    dy: i32,
    lines: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<uniform> R: Path;
@group(0) @binding(2) var<storage, read> cost: array<u32>;
@group(0) @binding(3) var<storage, read_write> total: array<u32>;

const LANES: u32 = 64u;
// The most disparities a line holds in workgroup memory (lib.rs refuses more).
const MAX_ND: u32 = 2048u;
const PER_LANE: u32 = MAX_ND / LANES;
const NONE: u32 = 0xffffffffu;

var<workgroup> prev: array<u32, MAX_ND>;
// The minimum of the pixel just done, in two slots used in turn: one is read while the
// other is reset for the next pixel.
var<workgroup> mins: array<atomic<u32>, 2>;

@compute @workgroup_size(64, 1, 1)
fn main(
    @builtin(workgroup_id) group: vec3<u32>,
    @builtin(local_invocation_index) lane: u32,
) {
    let line = group.x;
    if (line >= R.lines) {
        return;
    }
    let w = i32(P.width);
    let h = i32(P.height);
    let nd = P.ndisp;
    // Where the line enters: a path with a vertical step enters along its first row (the
    // first `width` lines), then along its first column (the rows not yet covered).
    let xs = select(0, w - 1, R.dx < 0);
    let ys = select(0, h - 1, R.dy < 0);
    var x: i32;
    var y: i32;
    if (R.dy != 0 && line < P.width) {
        x = i32(line);
        y = ys;
    } else {
        var j = i32(line);
        if (R.dy != 0) {
            j = j - w + 1;
        }
        x = xs;
        y = select(j, h - 1 - j, R.dy < 0);
    }
    if (lane == 0u) {
        atomicStore(&mins[0], NONE);
        atomicStore(&mins[1], NONE);
    }
    workgroupBarrier();
    // The first pixel: L = C.
    var at = u32(y * w + x) * nd;
    var mine = NONE;
    for (var k = lane; k < nd; k += LANES) {
        let c = cost[at + k];
        prev[k] = c;
        total[at + k] += c;
        mine = min(mine, c);
    }
    atomicMin(&mins[0], mine);
    workgroupBarrier();
    var prev_min = atomicLoad(&mins[0]);
    var slot = 1u;
    x += R.dx;
    y += R.dy;
    var l: array<u32, PER_LANE>;
    loop {
        if (x < 0 || x >= w || y < 0 || y >= h) {
            break;
        }
        at = u32(y * w + x) * nd;
        mine = NONE;
        var j = 0u;
        for (var k = lane; k < nd; k += LANES) {
            var best = min(prev[k], prev_min + P.p2);
            if (k > 0u) {
                best = min(best, prev[k - 1u] + P.p1);
            }
            if (k + 1u < nd) {
                best = min(best, prev[k + 1u] + P.p1);
            }
            let v = cost[at + k] + best - prev_min;
            l[j] = v;
            j++;
            total[at + k] += v;
            mine = min(mine, v);
        }
        // Every lane has read the previous pixel before any overwrites it.
        workgroupBarrier();
        j = 0u;
        for (var k = lane; k < nd; k += LANES) {
            prev[k] = l[j];
            j++;
        }
        atomicMin(&mins[slot], mine);
        workgroupBarrier();
        prev_min = atomicLoad(&mins[slot]);
        // The other slot was last read before the barrier above, and is next written after
        // the next pixel's first barrier.
        if (lane == 0u) {
            atomicStore(&mins[1u - slot], NONE);
        }
        slot = 1u - slot;
        x += R.dx;
        y += R.dy;
    }
}
