!> sph2p_solids: walls of any shape inside the tank (the solid_* and vertex_* parameters), at rest
!> or moving with a prescribed law. Every solid is a chain of straight segments in its pose at
!> t = 0: a polygon or rect (closed), a polyline (open), or a circle (a closed chain of segments
!> shorter than dx/4, whose sagitta is below 1e-3 dx for R >= 2 dx). Each segment carries the unit
!> normal that points into the fluid: out of an obstacle, into a container (solid_hollow), to the
!> left of a polyline's path. The signed distance d of a point from a solid is positive in the
!> fluid and negative in the solid: for a closed solid its sign is the winding-number inside test,
!> for a polyline that of the nearest segment (the mean normal of the two segments at a vertex),
!> and positive where the nearest point is a free end of a path (one more than dx from the tank's
!> sides: no solid lies beyond it).
!>
!> The ghost model treats a solid as it treats the tank walls: the fluid lattice continued into
!> the solid, every lattice site with -nl dx < d <= 0 a ghost (nl = ceil(2h/dx) layers, the
!> kernel support), with the unit normal and distance of its nearest point on the solid; fluid
!> sites with d <= 0 are left out. A straight solid along the lattice then looks exactly like a
!> tank wall; a sloping or curved one has the lattice cut along it, so its fluid and ghost
!> sites continue one another without a gap. The backstop's wall particles sit dx/2 behind the
!> surface (a fluid particle at rest at d > 0 never feels them, as on the tank walls, where the
!> fluid stands dx/2 in front of them). With the repulsive model the wall particles sit on the
!> surface and the fluid keeps d >= dx/2 from it, as in the tank.
!>
!> A moving solid is rigid: a point r0 of its pose at t = 0 is at
!>   r(t) = c + D(t) + R(theta(t)) (r0 - c),   c = (solid_xc, solid_yc)
!> with velocity V + omega x (r - c - D) and acceleration A + alpha x r' - omega^2 r',
!> r' = r - c - D. 'ramp': V(t) = V1 f(t), omega(t) = omega1 f(t), f rising linearly from 0 at
!> t0 to 1 at t0 + ramp and 0 after t1 (D and theta are its exact integrals); 'sine':
!> D(t) = a sin(2 pi (t - t0)/T), theta(t) = a_theta sin(...), zero before t0; 'table': D(t) and
!> theta(t) through samples (t_i, x_i, y_i, theta_i), counted from the first, a cubic Hermite on
!> each interval with the slopes (p_{i+1} - p_{i-1})/(t_{i+1} - t_{i-1}) inside and 0 at both ends
!> (position and velocity continuous, the acceleration finite), held before and after the samples.
module sph2p_solids
  use sph2p_kinds, only: dp, pi
  use sph2p_params, only: case_t, MAXB, SOLID_NONE, SOLID_POLYGON, SOLID_POLYLINE, SOLID_RECT, &
                          SOLID_CIRCLE, MOTION_FIXED, MOTION_RAMP, MOTION_SINE, MOTION_TABLE, MAXT
  implicit none
  private
  public :: solids_t, pose_t, solids_build, solid_distance, solid_pose, pose_apply, pose_vector, &
            solid_reach

  !> The solids of a case: their segments in the pose at t = 0 and their motion laws.
  type :: solids_t
    integer :: nseg = 0
    logical :: any = .false.        ! the case has a solid
    logical :: moving = .false.     ! one of them moves
    real(dp), allocatable :: ax(:), ay(:), bx(:), by(:)   ! segment ends (m)
    real(dp), allocatable :: snx(:), sny(:)              ! unit normal into the fluid
    integer :: first(MAXB) = 1, last(MAXB) = 0           ! the segments of each solid
    logical :: closed(MAXB) = .false., hollow(MAXB) = .false.
    ! a path's end away from the tank's sides (more than dx): no solid lies beyond it
    logical :: free_first(MAXB) = .false., free_last(MAXB) = .false.
    integer :: motion(MAXB) = MOTION_FIXED
    real(dp) :: u(MAXB) = 0, v(MAXB) = 0, omega(MAXB) = 0, t0(MAXB) = 0, t1(MAXB) = 0, &
                ramp(MAXB) = 0, amx(MAXB) = 0, amy(MAXB) = 0, amt(MAXB) = 0, period(MAXB) = 1, &
                xc(MAXB) = 0, yc(MAXB) = 0
    ! 'table': the samples solid k uses are tfirst(k) .. tlast(k) of tt, tx, ty, tth (s, m, m, rad)
    integer :: tfirst(MAXB) = 1, tlast(MAXB) = 0
    real(dp) :: tt(MAXT) = 0, tx(MAXT) = 0, ty(MAXT) = 0, tth(MAXT) = 0
    real(dp) :: reach(MAXB) = 0     ! largest distance of a point of the solid from its centre (m)
    real(dp) :: bx0(MAXB) = 0, bx1(MAXB) = 0, by0(MAXB) = 0, by1(MAXB) = 0  ! bounding box at t = 0
  end type solids_t

  !> The pose of one solid at a time: displacement D, rotation theta (rad), their rates, the
  !> acceleration A and angular acceleration, and the centre c + D.
  type :: pose_t
    real(dp) :: dx = 0, dy = 0, th = 0, cth = 1, sth = 0, u = 0, v = 0, om = 0, ax = 0, ay = 0, al = 0
    real(dp) :: cx = 0, cy = 0, x0 = 0, y0 = 0
  end type pose_t

contains

  !> The segments and motion laws of the solids of case c; stat /= 0 when they cannot be allocated.
  subroutine solids_build(c, sd, stat)
    type(case_t), intent(in) :: c
    type(solids_t), intent(out) :: sd
    integer, intent(out) :: stat
    integer :: k, n, i, nv, j
    real(dp) :: area
    real(dp), allocatable :: vx(:), vy(:)
    stat = 0
    sd%tt = c%table_t; sd%tx = c%table_x; sd%ty = c%table_y; sd%tth = c%table_theta
    ! count
    n = 0
    do k = 1, MAXB
      n = n + nseg_of(k)
    end do
    allocate (sd%ax(n), sd%ay(n), sd%bx(n), sd%by(n), sd%snx(n), sd%sny(n), stat=stat)
    if (stat /= 0) return
    sd%nseg = 0
    do k = 1, MAXB
      if (c%solid_shape(k) == SOLID_NONE) cycle
      sd%any = .true.
      call vertices(k, vx, vy, nv, stat)
      if (stat /= 0) then
        sd%any = .false.; sd%moving = .false.; return  ! no memory: as if no solid (stat says why)
      end if
      if (nv < 2) cycle
      sd%closed(k) = c%solid_shape(k) /= SOLID_POLYLINE
      sd%hollow(k) = sd%closed(k) .and. c%solid_hollow(k)
      sd%first(k) = sd%nseg + 1
      if (sd%closed(k)) then
        ! counter-clockwise order, then the normal is the right of the path for an obstacle
        area = 0
        do i = 1, nv
          j = merge(1, i + 1, i == nv)
          area = area + vx(i)*vy(j) - vx(j)*vy(i)
        end do
        if (area < 0) then
          vx(1:nv) = vx(nv:1:-1); vy(1:nv) = vy(nv:1:-1)
        end if
        do i = 1, nv
          j = merge(1, i + 1, i == nv)
          call add(vx(i), vy(i), vx(j), vy(j),.not. c%solid_hollow(k))
        end do
      else
        do i = 1, nv - 1
          call add(vx(i), vy(i), vx(i + 1), vy(i + 1), .false.)
        end do
        sd%free_first(k) = free_end(vx(1), vy(1)); sd%free_last(k) = free_end(vx(nv), vy(nv))
      end if
      sd%last(k) = sd%nseg
      sd%motion(k) = c%solid_motion(k)
      sd%u(k) = c%solid_u(k); sd%v(k) = c%solid_v(k); sd%omega(k) = c%solid_omega(k)
      sd%t0(k) = c%solid_t0(k); sd%t1(k) = c%solid_t1(k); sd%ramp(k) = c%solid_ramp(k)
      sd%amx(k) = c%solid_ax(k); sd%amy(k) = c%solid_ay(k); sd%amt(k) = c%solid_atheta(k)
      sd%period(k) = c%solid_period(k); sd%xc(k) = c%solid_xc(k); sd%yc(k) = c%solid_yc(k)
      sd%tfirst(k) = c%solid_table_first(k); sd%tlast(k) = c%solid_table_last(k)
      if (sd%motion(k) /= MOTION_FIXED) sd%moving = .true.
      sd%reach(k) = 0
      sd%bx0(k) = minval(vx(1:nv)); sd%bx1(k) = maxval(vx(1:nv))
      sd%by0(k) = minval(vy(1:nv)); sd%by1(k) = maxval(vy(1:nv))
      do i = 1, nv
        sd%reach(k) = max(sd%reach(k), hypot(vx(i) - sd%xc(k), vy(i) - sd%yc(k)))
      end do
      ! the ghosts of a container or behind a path lie up to ceil(2h/dx) dx beyond the vertices
      sd%reach(k) = sd%reach(k) + (2.0_dp*c%h_over_dx + 2.0_dp)*c%dx
    end do
  contains
    logical function free_end(xe, ye) result(free)
      real(dp), intent(in) :: xe, ye
      free = xe > c%dx .and. xe < c%tank_width - c%dx .and. ye > c%dx .and. ye < c%tank_height - c%dx
    end function free_end
    integer function nseg_of(kk) result(ns)
      integer, intent(in) :: kk
      select case (c%solid_shape(kk))
      case (SOLID_POLYGON)
        ns = max(0, c%solid_last(kk) - c%solid_first(kk) + 1)
      case (SOLID_POLYLINE)
        ns = max(0, c%solid_last(kk) - c%solid_first(kk))
      case (SOLID_RECT)
        ns = 4
      case (SOLID_CIRCLE)
        ns = circle_segments(kk)
      case default
        ns = 0
      end select
    end function nseg_of
    integer function circle_segments(kk) result(ns)
      integer, intent(in) :: kk
      ns = max(32, ceiling(2.0_dp*pi*c%solid_r(kk)/(0.25_dp*c%dx)))
    end function circle_segments
    subroutine vertices(kk, px, py, np, st)
      integer, intent(in) :: kk
      real(dp), allocatable, intent(out) :: px(:), py(:)
      integer, intent(out) :: np, st
      integer :: ii
      select case (c%solid_shape(kk))
      case (SOLID_POLYGON, SOLID_POLYLINE)
        np = max(0, c%solid_last(kk) - c%solid_first(kk) + 1)
      case (SOLID_RECT)
        np = 4
      case (SOLID_CIRCLE)
        np = circle_segments(kk)
      case default
        np = 0
      end select
      allocate (px(np), py(np), stat=st)
      if (st /= 0) return
      select case (c%solid_shape(kk))
      case (SOLID_POLYGON, SOLID_POLYLINE)
        px = c%vertex_x(c%solid_first(kk):c%solid_last(kk))
        py = c%vertex_y(c%solid_first(kk):c%solid_last(kk))
      case (SOLID_RECT)
        px = [c%solid_x0(kk), c%solid_x1(kk), c%solid_x1(kk), c%solid_x0(kk)]
        py = [c%solid_y0(kk), c%solid_y0(kk), c%solid_y1(kk), c%solid_y1(kk)]
      case (SOLID_CIRCLE)
        do ii = 1, np
          px(ii) = c%solid_x0(kk) + c%solid_r(kk)*cos(2.0_dp*pi*(ii - 1)/np)
          py(ii) = c%solid_y0(kk) + c%solid_r(kk)*sin(2.0_dp*pi*(ii - 1)/np)
        end do
      end select
    end subroutine vertices
    subroutine add(xa, ya, xb, yb, right)
      real(dp), intent(in) :: xa, ya, xb, yb
      logical, intent(in) :: right
      real(dp) :: l
      l = hypot(xb - xa, yb - ya)
      if (l <= 0.0_dp) return
      sd%nseg = sd%nseg + 1
      sd%ax(sd%nseg) = xa; sd%ay(sd%nseg) = ya; sd%bx(sd%nseg) = xb; sd%by(sd%nseg) = yb
      if (right) then
        sd%snx(sd%nseg) = (yb - ya)/l; sd%sny(sd%nseg) = -(xb - xa)/l
      else
        sd%snx(sd%nseg) = -(yb - ya)/l; sd%sny(sd%nseg) = (xb - xa)/l
      end if
    end subroutine add
  end subroutine solids_build

  !> Signed distance d (m) of the point (x, y) from solid k in its pose at t = 0 (> 0 in the
  !> fluid), and the unit normal (nx, ny) into the fluid at its nearest point (0 far away).
  !> Beyond far (m) outside the box of a closed solid only the sign is computed (d = +-far).
  pure subroutine solid_distance(sd, k, x, y, far, d, nx, ny)
    type(solids_t), intent(in) :: sd
    integer, intent(in) :: k
    real(dp), intent(in) :: x, y, far
    real(dp), intent(out) :: d, nx, ny
    integer :: i, ib, wind
    real(dp) :: ex, ey, l2, s, qx, qy, d2, best, sgn, tb
    best = huge(1.0_dp); ib = 0; tb = 0
    wind = 0
    d = huge(1.0_dp); nx = 0; ny = 0
    if (sd%last(k) < sd%first(k)) return
    if (sd%closed(k) .and. (x < sd%bx0(k) - far .or. x > sd%bx1(k) + far .or. y < sd%by0(k) - far &
                            .or. y > sd%by1(k) + far)) then
      ! far outside a closed solid's box: the fluid of an obstacle, the solid of a container
      d = merge(-far, far, sd%hollow(k)); return
    end if
    do i = sd%first(k), sd%last(k)
      ex = sd%bx(i) - sd%ax(i); ey = sd%by(i) - sd%ay(i)
      l2 = ex*ex + ey*ey
      s = min(1.0_dp, max(0.0_dp, ((x - sd%ax(i))*ex + (y - sd%ay(i))*ey)/l2))
      qx = sd%ax(i) + s*ex - x; qy = sd%ay(i) + s*ey - y
      d2 = qx*qx + qy*qy
      if (d2 < best) then
        best = d2; ib = i; tb = s
      end if
      ! crossings of the horizontal ray to +x (winding number)
      if (sd%ay(i) <= y) then
        if (sd%by(i) > y .and. ex*(y - sd%ay(i)) - ey*(x - sd%ax(i)) > 0) wind = wind + 1
      else
        if (sd%by(i) <= y .and. ex*(y - sd%ay(i)) - ey*(x - sd%ax(i)) < 0) wind = wind - 1
      end if
    end do
    if (ib == 0) return
    nx = sd%snx(ib); ny = sd%sny(ib)
    ! at a vertex the mean of the two segments' normals
    if (tb >= 1.0_dp .and. (ib < sd%last(k) .or. sd%closed(k))) then
      i = merge(sd%first(k), ib + 1, ib == sd%last(k))
      call mean_normal(nx, ny, sd%snx(i), sd%sny(i))
    else if (tb <= 0.0_dp .and. (ib > sd%first(k) .or. sd%closed(k))) then
      i = merge(sd%last(k), ib - 1, ib == sd%first(k))
      call mean_normal(nx, ny, sd%snx(i), sd%sny(i))
    end if
    if (sd%closed(k)) then
      ! inside the chain: the solid of an obstacle, the fluid of a container
      sgn = merge(-1.0_dp, 1.0_dp, (wind /= 0) .neqv. sd%hollow(k))
    else if ((tb <= 0.0_dp .and. ib == sd%first(k) .and. sd%free_first(k)) .or. &
             (tb >= 1.0_dp .and. ib == sd%last(k) .and. sd%free_last(k))) then
      ! nearest to a free end of a path (one away from the tank's sides): no solid lies beyond
      ! it. A bed that meets the side walls goes on beyond its ends; a gate drawn as a line from
      ! the bed leaves the water free to run under its lower end once it is lifted (no site lies
      ! beyond that end at t = 0, so none becomes a ghost there)
      sgn = 1.0_dp
    else
      sgn = merge(1.0_dp, -1.0_dp, (x - (sd%ax(ib) + tb*(sd%bx(ib) - sd%ax(ib))))*nx + &
                  (y - (sd%ay(ib) + tb*(sd%by(ib) - sd%ay(ib))))*ny > 0.0_dp)
    end if
    d = sgn*sqrt(best)
  contains
    pure subroutine mean_normal(ax_, ay_, bx_, by_)
      real(dp), intent(inout) :: ax_, ay_
      real(dp), intent(in) :: bx_, by_
      real(dp) :: l
      ax_ = ax_ + bx_; ay_ = ay_ + by_
      l = hypot(ax_, ay_)
      if (l > 0.0_dp) then
        ax_ = ax_/l; ay_ = ay_/l
      else
        ax_ = bx_; ay_ = by_
      end if
    end subroutine mean_normal
  end subroutine solid_distance

  !> The pose of solid k at time t (s).
  pure function solid_pose(sd, k, t) result(p)
    type(solids_t), intent(in) :: sd
    integer, intent(in) :: k
    real(dp), intent(in) :: t
    type(pose_t) :: p
    real(dp) :: tau, f, fi, w, sn, cs, te
    p%x0 = sd%xc(k); p%y0 = sd%yc(k)
    select case (sd%motion(k))
    case (MOTION_RAMP)
      ! f(t) rises over [t0, t0 + ramp] and stops at t1; fi is its integral from t0
      te = min(t, sd%t1(k))
      tau = te - sd%t0(k)
      if (tau > 0.0_dp) then
        if (tau < sd%ramp(k)) then
          fi = 0.5_dp*tau*tau/sd%ramp(k)
          f = tau/sd%ramp(k)
          if (t < sd%t1(k)) then
            p%ax = sd%u(k)/sd%ramp(k); p%ay = sd%v(k)/sd%ramp(k); p%al = sd%omega(k)/sd%ramp(k)
          end if
        else
          fi = tau - 0.5_dp*sd%ramp(k)
          f = 1.0_dp
        end if
        if (t >= sd%t1(k)) f = 0.0_dp
        p%dx = sd%u(k)*fi; p%dy = sd%v(k)*fi; p%th = sd%omega(k)*fi
        p%u = sd%u(k)*f; p%v = sd%v(k)*f; p%om = sd%omega(k)*f
      end if
    case (MOTION_SINE)
      tau = t - sd%t0(k)
      if (tau > 0.0_dp) then
        w = 2.0_dp*pi/sd%period(k)
        sn = sin(w*tau); cs = cos(w*tau)
        p%dx = sd%amx(k)*sn; p%dy = sd%amy(k)*sn; p%th = sd%amt(k)*sn
        p%u = sd%amx(k)*w*cs; p%v = sd%amy(k)*w*cs; p%om = sd%amt(k)*w*cs
        p%ax = -sd%amx(k)*w*w*sn; p%ay = -sd%amy(k)*w*w*sn; p%al = -sd%amt(k)*w*w*sn
      end if
    case (MOTION_TABLE)
      call table_pose(sd, k, t, p)
    case default
    end select
    p%cth = cos(p%th); p%sth = sin(p%th)
    p%cx = p%x0 + p%dx; p%cy = p%y0 + p%dy
  end function solid_pose

  !> The displacement, rotation and their first two rates of solid k's table at time t (s).
  pure subroutine table_pose(sd, k, t, p)
    type(solids_t), intent(in) :: sd
    integer, intent(in) :: k
    real(dp), intent(in) :: t
    type(pose_t), intent(inout) :: p
    integer :: a, b, lo, hi, mid
    real(dp) :: h, s, v(3), d(3), ddv(3)
    a = sd%tfirst(k); b = sd%tlast(k)
    if (b <= a) return
    if (t <= sd%tt(a)) return  ! at rest at the first sample: no displacement yet
    if (t >= sd%tt(b)) then  ! at rest at the last
      p%dx = sd%tx(b) - sd%tx(a); p%dy = sd%ty(b) - sd%ty(a); p%th = sd%tth(b) - sd%tth(a)
      return
    end if
    lo = a; hi = b  ! tt(lo) <= t < tt(hi), by bisection
    do while (hi - lo > 1)
      mid = (lo + hi)/2
      if (sd%tt(mid) <= t) then
        lo = mid
      else
        hi = mid
      end if
    end do
    h = sd%tt(hi) - sd%tt(lo); s = (t - sd%tt(lo))/h
    call hermite(sd%tx, v(1), d(1), ddv(1))
    call hermite(sd%ty, v(2), d(2), ddv(2))
    call hermite(sd%tth, v(3), d(3), ddv(3))
    p%dx = v(1) - sd%tx(a); p%dy = v(2) - sd%ty(a); p%th = v(3) - sd%tth(a)
    p%u = d(1); p%v = d(2); p%om = d(3)
    p%ax = ddv(1); p%ay = ddv(2); p%al = ddv(3)
  contains
    !> The cubic Hermite of samples f on [tt(lo), tt(hi)] at s: value, d/dt, d2/dt2.
    pure subroutine hermite(f, val, der, acc)
      real(dp), intent(in) :: f(:)
      real(dp), intent(out) :: val, der, acc
      real(dp) :: m0, m1, s2, s3
      m0 = slope(f, lo); m1 = slope(f, hi)
      s2 = s*s; s3 = s2*s
      val = (2*s3 - 3*s2 + 1)*f(lo) + (s3 - 2*s2 + s)*h*m0 + (-2*s3 + 3*s2)*f(hi) + (s3 - s2)*h*m1
      der = ((6*s2 - 6*s)*f(lo) + (3*s2 - 4*s + 1)*h*m0 + (-6*s2 + 6*s)*f(hi) + (3*s2 - 2*s)*h*m1)/h
      acc = ((12*s - 6)*f(lo) + (6*s - 4)*h*m0 + (-12*s + 6)*f(hi) + (6*s - 2)*h*m1)/(h*h)
    end subroutine hermite
    !> The slope at sample i: centred inside, 0 at the table's ends (at rest there).
    pure real(dp) function slope(f, i)
      real(dp), intent(in) :: f(:)
      integer, intent(in) :: i
      slope = 0
      if (i > a .and. i < b) slope = (f(i + 1) - f(i - 1))/(sd%tt(i + 1) - sd%tt(i - 1))
    end function slope
  end subroutine table_pose

  !> A point (x0, y0) of the pose at t = 0 moved to pose p: its position (x, y), velocity
  !> (u, v) (m/s) and acceleration (ax, ay) (m/s^2).
  pure subroutine pose_apply(p, x0, y0, x, y, u, v, ax, ay)
    type(pose_t), intent(in) :: p
    real(dp), intent(in) :: x0, y0
    real(dp), intent(out) :: x, y, u, v, ax, ay
    real(dp) :: rx, ry
    rx = p%cth*(x0 - p%x0) - p%sth*(y0 - p%y0)
    ry = p%sth*(x0 - p%x0) + p%cth*(y0 - p%y0)
    x = p%cx + rx; y = p%cy + ry
    u = p%u - p%om*ry; v = p%v + p%om*rx
    ax = p%ax - p%al*ry - p%om*p%om*rx
    ay = p%ay + p%al*rx - p%om*p%om*ry
  end subroutine pose_apply

  !> A direction (nx0, ny0) of the pose at t = 0 turned to pose p.
  pure subroutine pose_vector(p, nx0, ny0, nx, ny)
    type(pose_t), intent(in) :: p
    real(dp), intent(in) :: nx0, ny0
    real(dp), intent(out) :: nx, ny
    nx = p%cth*nx0 - p%sth*ny0
    ny = p%sth*nx0 + p%cth*ny0
  end subroutine pose_vector

  !> The largest distance (m) any point of solid k has moved between poses a and b.
  pure function solid_reach(sd, k, a, b) result(dmax)
    type(solids_t), intent(in) :: sd
    integer, intent(in) :: k
    type(pose_t), intent(in) :: a, b
    real(dp) :: dmax
    dmax = hypot(b%dx - a%dx, b%dy - a%dy) + abs(b%th - a%th)*sd%reach(k)
  end function solid_reach
end module sph2p_solids
