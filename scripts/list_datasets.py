"""List every dataset of an erosion result file with its shape, units and description, using h5py alone.

    python scripts/list_datasets.py RESULT.h5

Prints one line per dataset (path, shape, dtype, units, description, and the
columns and dimension labels where the file gives them), then the root
attributes saying what wrote the file. Exits with status 1, naming them, when
a dataset has no ``units`` or no ``description`` (the first files of layout
1, written before these attributes were added, have none).
"""

from __future__ import annotations

import sys

import h5py


def text(value) -> str:
    """An attribute as text (h5py returns bytes or numpy strings for some)."""
    if isinstance(value, bytes):
        return value.decode()
    if getattr(value, "ndim", 0) > 0:  # an array of names
        return ", ".join(text(v) for v in value.tolist())
    return str(value.item() if hasattr(value, "item") else value)


def main(path: str) -> int:
    datasets: list[tuple[str, h5py.Dataset]] = []
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: datasets.append((name, obj)) if isinstance(obj, h5py.Dataset) else None)
        missing = []
        for name, ds in datasets:
            units, description = text(ds.attrs.get("units", "")), text(ds.attrs.get("description", ""))
            if not units or not description:
                missing.append(name)
            extra = []
            if "columns" in ds.attrs:
                extra.append(f"columns: {text(ds.attrs['columns'])}")
            labels = [d.label for d in ds.dims]
            if any(labels):
                extra.append(f"axes: {', '.join(labels)}")
            print(f"/{name}  {ds.shape} {ds.dtype}  [{units}]  {description}" + (f"  ({'; '.join(extra)})" if extra else ""))
        print()
        for key in sorted(f.attrs):
            if key.endswith("_version") or key in ("command_line", "scenario_sha256", "created", "status"):
                print(f"{key} = {text(f.attrs[key])}")
    if missing:
        print(f"{path}: {len(missing)} dataset(s) without units or description: {', '.join(missing)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python scripts/list_datasets.py RESULT.h5")
    sys.exit(main(sys.argv[1]))
