"""The Sec. IV-A gradient filter: ghosts at depth edges go, flat walls stay, invalid pixels are inert."""

import numpy as np
import pytest
from scipy import ndimage

from stack.core import CameraIntrinsics, DepthFrame, Pose2D
from stack.core.config import DepthFilterConfig
from stack.perception.depth_filter import drop_mask, filter_depth, gradient_magnitude

H, W = 90, 160
K = CameraIntrinsics(W, H, 84.0, 81.0, 79.5, 44.5)
EDGE_COL = 80  # near wall for u < 80, far wall for u >= 80


def scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A depth image built by hand, the mask of its ghost pixels and the mask of flat wall pixels.

    Rows 0-14: no return (open space above the walls). Below: two fronto-parallel walls, 1.2 m
    for u < 80 and 2.6 m for u >= 80, standing on the floor (z = h / y, h = 0.15 m, which has
    real gradients) and cut off by the 3 m range; mixed pixels on the edge column, with depths
    between the two walls. Depth noise std 0.002 z^2.
    """
    wall = np.where(np.arange(W) < EDGE_COL, 1.2, 2.6)[None, :]
    y = (np.arange(H) - K.cy) / K.fy
    with np.errstate(divide="ignore"):
        floor = np.where(y > 0, 0.15 / y, np.inf)[:, None]
    z = np.minimum(wall, floor)
    z[:15] = 0.0
    z[z > 3.0] = 0.0
    valid = z > 0
    z[valid] += rng.normal(0.0, 1.0, valid.sum()) * 0.002 * z[valid] ** 2
    # Flat wall pixels: the 5 x 5 Sobel support lies on one wall plane (not the edge, the floor
    # or the no-return band).
    left = np.arange(W)[None, :] < EDGE_COL
    on_wall = (wall < floor) & (np.arange(H) >= 15)[:, None]
    flat = ndimage.binary_erosion(on_wall & left, np.ones((5, 5)))
    flat |= ndimage.binary_erosion(on_wall & ~left, np.ones((5, 5)))
    ghosts = np.zeros((H, W), dtype=bool)
    ghosts[15:60, EDGE_COL] = True
    ghosts &= wall < floor  # where the edge column sees the far wall, not the floor
    z[ghosts] = rng.uniform(1.3, 2.5, ghosts.sum())
    return z.astype(np.float32), ghosts, flat


def frame_of(depth: np.ndarray) -> DepthFrame:
    return DepthFrame(depth, K, Pose2D(0.0, 0.0, 0.0), 0.15, 0.0)


def test_removes_injected_edge_ghosts_and_keeps_flat_walls() -> None:
    depth, ghosts, walls = scene(np.random.default_rng(0))
    assert ghosts.sum() > 20 and walls.sum() > 3000
    out = filter_depth(frame_of(depth)).depth_m
    assert np.all(out[ghosts] == 0), "every mixed pixel on the edge is removed"
    kept = np.count_nonzero(out[walls] > 0) / walls.sum()
    assert kept > 0.99, f"flat walls away from the edge are kept ({kept:.3f})"
    # The walls' top row borders the no-return band: the band must not eat it.
    assert np.count_nonzero(out[15, :EDGE_COL - 3] > 0) >= EDGE_COL - 4
    assert np.all(out[depth == 0] == 0)
    kept_pixels = out > 0
    np.testing.assert_array_equal(out[kept_pixels], depth[kept_pixels])


@pytest.mark.parametrize("domain", ["depth", "disparity"])
def test_threshold_is_twice_the_median_of_valid_pixels(domain: str) -> None:
    depth, _, _ = scene(np.random.default_rng(1))
    valid = depth > 0
    signal = depth if domain == "depth" else np.where(valid, 1.0 / np.where(valid, depth, 1.0), 0.0)
    mag = gradient_magnitude(signal.astype(np.float32), 5)
    threshold = 2.0 * np.median(mag[valid])
    cfg = DepthFilterConfig(domain=domain)
    np.testing.assert_array_equal(drop_mask(depth, cfg), valid & (mag > threshold))
    looser = drop_mask(depth, DepthFilterConfig(median_factor=4.0, domain=domain))
    assert looser.sum() < drop_mask(depth, cfg).sum()


def test_invalid_pixels_add_no_gradient() -> None:
    depth = np.full((H, W), 2.0, dtype=np.float32)
    depth[:, :40] = 0.0  # a no-return block next to a flat wall
    mag = gradient_magnitude(depth, 5)
    assert np.allclose(mag[:, 40:], 0.0)


def test_disabled_passes_the_frame_through() -> None:
    depth, _, _ = scene(np.random.default_rng(2))
    frame = frame_of(depth)
    assert filter_depth(frame, DepthFilterConfig(enabled=False)) is frame
    assert not drop_mask(depth, DepthFilterConfig(enabled=False)).any()


def test_empty_frame_stays_empty() -> None:
    frame = frame_of(np.zeros((H, W), dtype=np.float32))
    assert not filter_depth(frame).depth_m.any()


def slanted_wall(depth_offset_m: float = 0.4) -> np.ndarray:
    """A wall parallel to the optical axis, ``depth_offset_m`` to the right, 0.5-3 m ahead (the
    inner wall of a turn seen at a grazing angle), above a floor; no return elsewhere."""
    u = np.arange(W)[None, :] - K.cx
    y = (np.arange(H)[:, None] - K.cy) / K.fy
    with np.errstate(divide="ignore"):
        wall = np.where(u > 0, depth_offset_m * K.fx / u, np.inf) * np.ones((H, 1))
        floor = np.where(y > 0, 0.15 / y, np.inf) * np.ones((1, W))
    z = np.minimum(wall, floor)
    z[(z > 3.0) | (z < 0.5)] = 0.0
    return z.astype(np.float32)


def test_disparity_domain_keeps_a_grazing_wall_the_depth_domain_drops_and_still_drops_ghosts() -> None:
    z = slanted_wall()
    on_wall = (z > 2.0) & (np.abs(z - 0.4 * K.fx / np.maximum(np.arange(W) - K.cx, 1e-9)[None, :]) < 1e-4)
    assert on_wall.sum() > 30
    in_depth = drop_mask(z, DepthFilterConfig(domain="depth"))
    in_disparity = drop_mask(z, DepthFilterConfig(domain="disparity"))
    assert in_depth[on_wall].mean() > 0.5  # the paper's filter drops most of the far wall
    assert in_disparity[on_wall].mean() < 0.1  # in disparity the plane's gradient is constant
    depth, ghosts, _ = scene(np.random.default_rng(0))
    assert drop_mask(depth, DepthFilterConfig(domain="disparity"))[ghosts].all()


def _scipy_gradient(signal: np.ndarray, ksize: int) -> np.ndarray:
    """The gradient with every invalid pixel filled by scipy's exact Euclidean transform."""
    import cv2

    invalid = signal <= 0
    nearest = ndimage.distance_transform_edt(invalid, return_distances=False, return_indices=True)
    filled = signal[nearest[0], nearest[1]]
    gx = cv2.Sobel(filled, cv2.CV_32F, 1, 0, ksize=ksize, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(filled, cv2.CV_32F, 0, 1, ksize=ksize, borderType=cv2.BORDER_REPLICATE)
    return np.asarray(cv2.magnitude(gx, gy), dtype=np.float32)


@pytest.mark.parametrize("reach", [1, 2, 3])
def test_the_local_fill_takes_scipys_nearest_valid_pixel(reach: int) -> None:
    from stack.perception.nearest_fill import fill_near_valid

    rng = np.random.default_rng(reach)
    compared = 0
    for _ in range(300):
        h, w = rng.integers(5, 40, size=2)
        if rng.random() < 0.5:
            invalid = rng.random((h, w)) < rng.uniform(0.05, 0.95)
        else:  # blobs, as no-return regions are
            invalid = ndimage.gaussian_filter(rng.random((h, w)), rng.uniform(0.5, 3.0)) > rng.uniform(0.3, 0.7)
        if invalid.all() or not invalid.any():
            continue
        signal = rng.random((h, w)).astype(np.float32)
        nearest = ndimage.distance_transform_edt(invalid, return_distances=False, return_indices=True)
        near = ndimage.maximum_filter((~invalid).astype(np.uint8), size=2 * reach + 1, mode="constant") > 0
        out = fill_near_valid(signal, ~invalid, reach)
        np.testing.assert_array_equal(out[near], signal[nearest[0], nearest[1]][near])
        np.testing.assert_array_equal(out[~invalid], signal[~invalid])
        compared += int(np.count_nonzero(near & invalid))
    assert compared > 1000  # many filled pixels, ties among them


@pytest.mark.parametrize("world", ["s_bend:10011", "building_31"])
@pytest.mark.parametrize("domain", ["depth", "disparity"])
def test_the_filter_drops_what_scipys_full_fill_drops_on_rendered_frames(world: str, domain: str) -> None:
    from stack.core.config import StackConfig
    from stack.runtime.latency import LatencyRecorder
    from stack.runtime.loop import Controls
    from stack.runtime.simulated import SimPlatform
    from stack.world.spec import load_world

    cfg = DepthFilterConfig(domain=domain)
    platform = SimPlatform(load_world(world), StackConfig(), 0, LatencyRecorder("budget"), Controls())
    p = platform.vehicle.pose()
    filled = 0
    for k in range(8):
        frame = platform.camera.render(Pose2D(p.x, p.y, p.yaw + 0.8 * k), 0.0, platform.rng)
        depth = frame.depth_m
        valid = depth > 0
        filled += int(0 < valid.sum() < valid.size)  # no-return pixels to fill
        signal = depth if domain == "depth" else np.where(valid, 1.0 / np.where(valid, depth, 1.0), 0.0)
        reference = _scipy_gradient(signal.astype(np.float32), cfg.sobel_ksize)
        # the Sobel outputs at valid pixels are identical; OpenCV's magnitude then moved the last
        # bit of a few valid pixels with the (unused) values of invalid pixels nearby
        np.testing.assert_allclose(gradient_magnitude(signal.astype(np.float32), cfg.sobel_ksize)[valid],
                                   reference[valid], rtol=1e-6, atol=0)
        threshold = cfg.median_factor * float(np.median(reference[valid]))
        np.testing.assert_array_equal(drop_mask(depth, cfg), valid & (reference > max(threshold, 1e-6)))
    assert filled >= 4
