"""The laboratory: the studies and benchmarks that chose and measure the product's methods.

It imports the product (baker, viewer, dirlight) and the product never imports it: `dirlight
study NAME` finds these through the `dirlight.studies` entry point (pyproject.toml), so the
studies are a plug-in of the command line, not a part of it. Each module has `main(argv)`, and
`python3 -m lab.MODULE ARGS` runs the same as `dirlight study NAME ARGS`.
"""

# name -> (module, one line for `dirlight study --list`, the extras it needs: baker/extras.py)
STUDIES = {
    "atlasbench": ("lab.atlasbench", "the lightmap atlas: map filled by xatlas against the repacker, and its error",
                   ("reference",)),
    "daskbench": ("lab.daskbench", "the local bake against --dask local:1 and local:2, interleaved: seconds, overhead, "
                                   "identical or not, task profile", ("cluster",)),
    "denoise": ("lab.denoisestudy", "the gathered light's filters (none, chart, OIDN) against a high-sample bake: "
                                    "rel. MAE of the sun-free irradiance and SH, seconds", ("denoise",)),
    "dirstudy": ("lab.dirstudy", "direction filter radius and fit measure, refitted from SCENE's bake", ("reference",)),
    "fitspheres": ("lab.spherefit", "fit N spheres to a closed mesh: volume IoU and surface distance against N", ()),
    "occluderbench": ("lab.occluderbench", "the occluder passes' cost by count, coverage and scale; the prop pass "
                                           "per grid resolution (--props)", ()),
    "occlusionstudy": ("lab.occlusionstudy", "the occlusion formulas against Monte Carlo ray casting", ()),
    "propstudy": ("lab.propstudy", "rigid-prop shadows against Mitsuba renders with the prop mesh: grid resolutions, "
                                   "fitted sphere sets, pass cost", ("reference",)),
    "raybench": ("lab.raybench", "the bake's ray rate against raw embreex casting the same rays", ()),
    "referencebench": ("lab.referencebench", "the Mitsuba reference's render time and its noise floor between two seeds",
                       ("reference",)),
    "reflstudy": ("lab.reflstudy", "the reflection probes: accuracy, bake cost, the specular split", ("reference",)),
    "scalebench": ("lab.scalebench", "the post passes and the seam stage on a scene's own atlas (no rays)", ()),
    "seambench": ("lab.seambench", "seam stitching time and memory against seam texels, and the stitch-point density",
                  ("charts",)),
    "shadowstudy": ("lab.shadowstudy", "character shadows against Mitsuba renders with the actual capsules", ("reference",)),
    "soak": ("lab.soak", "many frames and reloads headless: resident memory and live GL objects, start and end", ()),
    "stages": ("lab.stages", "one bake with every stage timed: where the bake's time goes", ()),
    "sunstudy": ("lab.sunstudy", "the sun layer's mask encodings against texel density, against Mitsuba", ("reference",)),
}
