"""Messages and files the live view's tests share: plain objects shaped like the LCM types."""
from types import SimpleNamespace

ORIGIN = (583000.0, 4507000.0)


def pose(utime, x, y, yaw=0.0, covariance=None, converged=False):
    covariance = covariance if covariance is not None else [[4.0, 0, 0], [0, 1.0, 0], [0, 0, 0.01]]
    return SimpleNamespace(utime=utime, x=x, y=y, yaw=yaw, covariance=covariance, converged=converged,
                           cluster_weight=0.9, effective_particles=1000.0, particles=2000)


def odometry(utime, forward, left=0.0, dyaw=0.0, valid=True):
    return SimpleNamespace(utime=utime, valid=valid, forward=forward, left=left, dyaw=dyaw)


def particles(utime, x, y):
    return SimpleNamespace(utime=utime, total=5000, count=len(x), x=list(x), y=list(y), yaw=[0.0] * len(x))


def truth_csv(path, rows):
    path.write_text("utime,x,y,yaw,scale,metres_per_pixel\n"
                    + "".join(f"{u},{x},{y},{a},1.0,0.9\n" for u, x, y, a in rows))
    return path
