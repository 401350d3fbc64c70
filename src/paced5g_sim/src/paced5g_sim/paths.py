"""Where this package's config files are, in the source tree or an installed share (ROS-free)."""
import os


def config_dir():
    """The package's config/ directory."""
    here = os.path.dirname(os.path.abspath(__file__))
    cand = os.path.normpath(os.path.join(here, "..", "..", "config"))
    if os.path.isdir(cand):
        return cand
    try:
        import rospkg

        return os.path.join(rospkg.RosPack().get_path("paced5g_sim"), "config")
    except Exception as e:  # noqa: BLE001 - any lookup failure means "not found"
        raise FileNotFoundError("config/ of paced5g_sim not found: %s" % e) from None


def resolve(name_or_path, subdir):
    """An existing file path as is, else ``config/<subdir>/<name>[.yaml]``."""
    if os.path.isfile(name_or_path):
        return name_or_path
    base = name_or_path if name_or_path.endswith(".yaml") else name_or_path + ".yaml"
    path = os.path.join(config_dir(), subdir, base)
    if not os.path.isfile(path):
        avail = sorted(f[:-5] for f in os.listdir(os.path.dirname(path)) if f.endswith(".yaml")) \
            if os.path.isdir(os.path.dirname(path)) else []
        raise FileNotFoundError("no file %r and no %s named %r (available: %s)"
                                % (name_or_path, subdir, name_or_path, ", ".join(avail)))
    return path
