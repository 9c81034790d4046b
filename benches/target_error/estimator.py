# The temporal variance estimate of target-error mode (DESIGN.md §5), first against second
# differences of successive strata: mean estimate / true variance of a stratified mean
# with one jittered sample per stratum, over 20 000 replicas. `python3 estimator.py`
# (needs numpy).
import numpy as np
rng=np.random.default_rng(1)
def sim(f,n,reps=20000):
    k=np.arange(n)
    t=(k+rng.random((reps,n)))/n
    L=f(t)
    val=L.mean(1)
    var=val.var()
    d1=np.diff(L,axis=1); e1=(d1**2).sum(1)*(1/n)**2*n/(2*(n-1))
    d2=L[:,2:]-2*L[:,1:-1]+L[:,:-2]; e2=(d2**2).sum(1)/6*(1/n)**2*n/(n-2)
    return var,e1.mean()/var,e2.mean()/var
for name,f in [('step.3',lambda t:np.where(t<0.3,1,0.25)),('step.55',lambda t:np.where(t<0.55,1,0.25)),('step.19',lambda t:np.where(t<0.19,1,0.25)),('ramp',lambda t:t),('sin2',lambda t:np.sin(2*np.pi*2*t)),('2steps',lambda t:np.where((t>0.21)&(t<0.63),3.4,0.8)),('bump',lambda t:np.exp(-((t-0.5)/0.05)**2))]:
    for n in [8,16,32]:
        v,a,b=sim(f,n); print(f"{name:8s} n={n:2d} var={v:.2e} first/true={a:6.2f} second/true={b:6.2f}")
