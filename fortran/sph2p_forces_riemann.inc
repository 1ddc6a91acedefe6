! Body of the scheme = 'riemann' evaluation (sph2p_forces), compiled once per kernel and periodicity:
! the including subroutine renames the kernel's (dW/dr)/r and W functions to kfac and kw, and the
! pair displacement functions to px, py, and sets tv and general as for sph2p_forces_paper.inc. The
! formulas are in the header of sph2p_forces.
type(model_t), intent(in) :: m
type(state_t), intent(inout) :: s
integer :: i, j, k, phi
real(dp) :: xi, yi, ui, vi, rhoi, pri, zi, dxij, dyij, r2, r, q, fac, vx, vy, vdr, rhoj, mj, volj
real(dp) :: dri, xsx, xsy, pt, kn, kd, nhxi, nhyi, w, vf, mui, pj, zj, zs, du, beta
real(dp) :: spx, spy, svx, svy, pabs, fx, fy, pk, grav, rmin, pl, pr
real(dp) :: h, hinv, ak, ag, s2, eta2, epsf, kappa, eta, xhi, yhi
logical :: st, gren, lam, xs, nvi, cc, ghost, noslip, cpair
real(dp) :: di, bw
real(dp) :: bgx, bgy, vi2, w2
real(dp) :: dci, conci, diffi, cwx, cwy, wc, dcol

h = m%h; hinv = m%hinv; ak = m%akern; ag = m%agrad; s2 = m%support2; eta2 = m%eta2
epsf = m%eps_iface; grav = m%gravity; eta = m%riemann_eta
xhi = m%ghost_xhi; yhi = m%ghost_yhi
rmin = 1.0e-9_dp*h
st = m%st_on; cpair = m%csf_pair; gren = m%grenier_on; lam = m%laminar; xs = m%xsph_on; cc = m%conc_on
ghost = m%ghost_on; noslip = m%laminar .and. m%no_slip

!$omp parallel do schedule(dynamic, 64) default(none) &
!$omp shared(m, s, h, hinv, ak, ag, s2, eta2, epsf, st, cpair, gren, lam, xs, cc, ghost, grav, eta, xhi, yhi, &
!$omp   rmin, noslip) &
!$omp private(i, j, k, phi, xi, yi, ui, vi, rhoi, pri, zi, dxij, dyij, r2, r, q, fac, vx, vy, &
!$omp   vdr, rhoj, mj, volj, spx, spy, svx, svy, dri, xsx, xsy, pt, kn, kd, nhxi, nhyi, w, &
!$omp   vf, mui, kappa, nvi, cwx, cwy, wc, dcol, pabs, dci, conci, diffi, fx, fy, pk, pj, zj, zs, du, beta, &
!$omp   pl, pr, di, bw, bgx, bgy, vi2, w2)
do i = 1, s%nf
  xi = s%x(i); yi = s%y(i); ui = s%u(i); vi = s%v(i)
  rhoi = s%rho(i); pri = s%p(i); phi = s%phase(i)
  zi = rhoi*s%cs(i)
  mui = m%mu(phi); pabs = abs(pri)
  ! pressure part sum_j V_j (2 P*_ij [+ R]) grad W (divided by rho_i at the end), viscous part
  ! sum_j m_j (...) grad W, continuity sum_j V_j (v_i - v*_ij).e_ij W' (times 2 rho_i at the end)
  spx = 0; spy = 0; svx = 0; svy = 0; dri = 0; xsx = 0; xsy = 0; kn = 0; kd = 0
  dci = 0; conci = s%conc(i); diffi = m%diff(phi)
  nvi = .false.
  bgx = 0; bgy = 0; vi2 = s%vol(i)**2
  if (general .and. st) then
    nvi = s%nvalid(i); nhxi = s%nhx(i); nhyi = s%nhy(i)
    if (nvi) kd = s%vol(i)*m%w0
  end if
  cwx = 0; cwy = 0
  dcol = 1.0_dp
  if (phi == 1) dcol = -1.0_dp   ! c_j - c_i for a neighbour of the other phase (colour 1 in water)
  do k = s%nl_start(i), s%nl_start(i + 1) - 1
    j = s%nl_j(k)
    dxij = px(m, xi - s%x(j)); dyij = py(m, yi - s%y(j))
    r2 = dxij*dxij + dyij*dyij
    if (r2 >= s2) cycle
    r = sqrt(r2)
    q = r*hinv
    fac = kfac(q, ag, h)
    vx = ui - s%u(j); vy = vi - s%v(j)
    vdr = vx*dxij + vy*dyij
    volj = s%vol(j); rhoj = s%rho(j); pj = s%p(j)
    ! the Riemann problem along e_ij: i left, j right, dU = U_L - U_R = -v_ij.e_ij (> 0 approaching)
    zj = rhoj*s%cs(j); zs = zi + zj
    du = -vdr/max(r, rmin)
    beta = min(eta*max(du, 0.0_dp)*(rhoi + rhoj)/zs, 1.0_dp)
    ! states reconstructed hydrostatically to the pair's midpoint
    pl = pri + 0.5_dp*grav*rhoi*dyij; pr = pj - 0.5_dp*grav*rhoj*dyij
    ! 2 P* = 2 (Z_j p_L + Z_i p_R + Z_i Z_j dU beta)/(Z_i + Z_j), plus twice the ambient pressure
    pt = 2.0_dp*(zj*pl + zi*pr + zi*zj*du*beta)/zs + m%pamb2
    ! (v_i - v*).e_ij W' = (Z_j v_ij.e_ij + p_L - p_R) W'/(Z_i + Z_j), with W' e_ij = fac r_ij
    dri = dri + volj*fac*(zj*vdr + (pl - pr)*r)/zs
    if (general .and. gren) then
      if (s%phase(j) /= phi) pt = pt + epsf*(pabs + abs(pj))
    end if
    pt = volj*pt*fac
    spx = spx + pt*dxij; spy = spy + pt*dyij
    if (tv) then
      w2 = (vi2 + volj*volj)*fac
      bgx = bgx + w2*dxij; bgy = bgy + w2*dyij
    end if
    if (general .and. lam) then
      mj = s%mass(j)
      vf = mj*(mui + m%mu(s%phase(j)))*fac*r2/(rhoi*rhoj*(r2 + eta2))
      svx = svx - vf*vx; svy = svy - vf*vy
    end if
    if (general .and. xs) then
      if (s%phase(j) == phi) then
        w = kw(q, ak)*s%mass(j)*2.0_dp/(rhoi + rhoj)
        xsx = xsx - w*vx; xsy = xsy - w*vy
      end if
    end if
    if (general .and. cc) dci = dci + (diffi + m%diff(s%phase(j)))*(conci - s%conc(j))*fac*r2/(r2 + eta2)
    if (nvi) then
      if (s%nvalid(j)) then
        kn = kn + volj*fac*((s%nhx(j) - nhxi)*dxij + (s%nhy(j) - nhyi)*dyij)
        kd = kd + volj*kw(q, ak)
      end if
      if (cpair) then
        if (s%phase(j) /= phi) then
          ! colour jump weighted by 2 rho_i/(rho_i + rho_j): the density-weighted interface colour
          wc = volj*fac*dcol*2.0_dp*rhoi/(rhoi + s%rho(j))
          cwx = cwx + wc*dxij; cwy = cwy + wc*dyij
        end if
      end if
    end if
  end do
  fx = -spx/rhoi - svx
  fy = -spy/rhoi - svy
  if (nvi) then
    kappa = -kn/kd
    if (.not. cpair) then
      cwx = s%cnx(i); cwy = s%cny(i)
    end if
    fx = fx + m%sigma*kappa*cwx/rhoi
    fy = fy + m%sigma*kappa*cwy/rhoi
  end if
  if (ghost) then
    ! ghost k: i's density, sound speed and phase (Z_k = Z_i), volume dx^2, the hydrostatically
    ! extrapolated pressure p_k = p_i + rho_i g (y_i - y_k), and i's velocity with the components
    ! normal to the wall(s) it lies behind reversed (free-slip mirror image; a corner ghost reverses
    ! both): v_i - v_k = (2 u_i, 0) behind a side wall, (0, 2 v_i) behind the bottom or the lid,
    ! 2 v_i in a corner.
    do k = s%gl_start(i), s%gl_start(i + 1) - 1
      j = s%gl_k(k)
      dxij = px(m, xi - s%xg(j)); dyij = py(m, yi - s%yg(j))
      r2 = dxij*dxij + dyij*dyij
      if (r2 >= s2) cycle
      r = sqrt(r2)
      fac = kfac(r*hinv, ag, h)
      pk = pri + rhoi*grav*dyij
      vx = 0; vy = 0
      if (s%xg(j) < 0.0_dp .or. s%xg(j) > xhi) vx = 2.0_dp*ui
      if (s%yg(j) < 0.0_dp .or. s%yg(j) > yhi) vy = 2.0_dp*vi
      vdr = vx*dxij + vy*dyij
      du = -vdr/max(r, rmin)
      beta = min(eta*max(du, 0.0_dp)*rhoi/zi, 1.0_dp)
      ! reconstructed to the midpoint p_L = p_R = p_i + rho_i g (y_i - y_k)/2, so 2 P* = p_i + p_k + ...
      pt = m%vol0*(pri + pk + m%pamb2 + zi*du*beta)*fac
      fx = fx - pt*dxij/rhoi
      fy = fy - pt*dyij/rhoi
      dri = dri + m%vol0*fac*0.5_dp*vdr
      if (tv) then
        w2 = (vi2 + m%vol0*m%vol0)*fac
        bgx = bgx + w2*dxij; bgy = bgy + w2*dyij
      end if
      if (general .and. noslip) then
        ! no-slip wall for the laminar term, as in the paper body (Morris, Fox & Zhu 1997):
        ! v_ik = bw (v_i - U_w), bw = 1 + d_k/d_i <= 1.5, U_w = (lid_velocity, 0) behind the lid
        di = max(s%gnx(j)*xi + s%gny(j)*yi - s%gc(j), 1.0e-3_dp*m%dx)
        bw = min(1.5_dp, 1.0_dp - (s%gnx(j)*s%xg(j) + s%gny(j)*s%yg(j) - s%gc(j))/di)
        vf = m%vol0*2.0_dp*mui*fac*r2/(rhoi*(r2 + eta2))*bw
        fx = fx + vf*(ui - merge(m%lid_u, 0.0_dp, s%gny(j) < -0.5_dp)); fy = fy + vf*vi
      end if
    end do
    call wall_backstop(m, s, i, fx, fy)
  else
    call wall_repulsive(m, s, i, fx, fy)
  end if
  s%ax(i) = fx + m%fbx; s%ay(i) = fy - grav + m%fby; s%drho(i) = 2.0_dp*rhoi*dri
  s%mumax(i) = sqrt(ui*ui + vi*vi)
  if (general .and. cc) s%dconc(i) = m%vol0*dci
  if (general .and. xs) then
    s%xv(i) = m%xsph*xsx; s%yv(i) = m%xsph*xsy
  end if
  if (tv) then
    ! background-pressure acceleration a_b = -(p_b/m_i) sum_j (V_i^2 + V_j^2) grad_i W_ij, carried
    ! in xv, yv (the drift adds dt/2 a_b; transport_velocity excludes XSPH)
    s%xv(i) = -m%pb(phi)/s%mass(i)*bgx; s%yv(i) = -m%pb(phi)/s%mass(i)*bgy
  end if
end do
!$omp end parallel do
