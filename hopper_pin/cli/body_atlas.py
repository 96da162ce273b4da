"""``hopper atlas`` on a body with several feet: its settings (the search as ``find-gait`` has it:
the options given, the file's stored start filling what they leave out)."""

from __future__ import annotations

import argparse

from hopper_pin.cli.atlas_common import AtlasCommand, atlas_options
from hopper_pin.cli.body_gait import body_search
from hopper_pin.cli.common import UsageError, check_shared, overrides


def settings(args: argparse.Namespace, desc) -> AtlasCommand:
    """The body's atlas from the options: the grid's axes its numeric registry parameters, one
    search (section, feet down, symmetry, held coordinates and start) for every cell."""
    from hopper_pin.atlas import AtlasSettings, BodyAtlasSpec, BodyAtlasTask, body_atlas_meta, fingerprint
    from hopper_pin.engine import backend_name
    from hopper_pin.model import body_from_description

    maps = check_shared(args, body=True)
    backend = backend_name(maps.body_backend)  # the driver's choice travels with the tasks
    if args.scan is not None:
        raise UsageError(
            f"--scan: a body has no scan ({desc.source}); its search starts from the stored start or --guess"
        )
    options = atlas_options(args)
    body = body_from_description(desc, overrides(args.set))
    start = body_search(args, body)
    spec = BodyAtlasSpec.of(body, start, args.contact or "unilateral")
    spec.check(options.grid)
    atlas = AtlasSettings(
        rtol=maps.rtol, atol=maps.atol, tol=args.tol, ds=options.ds, ds_max=options.ds_max,
        max_points=args.max_points, backend=backend,
    )  # fmt: skip
    meta = body_atlas_meta(spec, options.grid, atlas)
    return AtlasCommand(
        body.name, True, spec, BodyAtlasTask, options.grid, atlas, fingerprint(spec, options.grid, atlas),
        meta, f"{body.name} atlas ({start.section})", tuple(meta["coordinates"]), options.out, options.formats,
        options.workers, options.scheduler, args.quiet,
    )  # fmt: skip
