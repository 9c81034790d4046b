# The spatial estimate of target-error mode (DESIGN.md §5) from 16 positions on: the
# aligned blocks' spread (what staa uses, "old") against estimates from pairs of positions
# in the stratified set's elementary boxes (each box of area 2/m of an Owen-scrambled
# (0, 2)-sequence's first m points holds two): the boxes' pairs of one shape chosen by
# the plane's gradient ("P"), the least over the shapes ("S2", "min box"), the mean of the
# two least ("S4"), the second least ("S5"), each with the blocks' spread over sqrt(k)
# as a floor. Mean estimate / mean squared error over 4000 replicas (a random field
# each), and how often an estimate is under a quarter of its replica's squared error.
# `python3 benches/target_error/box_pairs.py [field ...]` (needs numpy; ~30 s).
# Not used by staa: the box pairs are 1.5-2x less conservative at edges but
# under-estimate independent noise by 15-30 % (DESIGN.md §5, docs/BENCHMARKS.md).
import numpy as np, sys
M32=0xffffffff
def sobol2(n):
    i=np.arange(n,dtype=np.uint64)
    # dim0: bit reversal
    x0=np.zeros(n,dtype=np.uint64); x1=np.zeros(n,dtype=np.uint64)
    # dim1 direction numbers: v_k = Pascal matrix mod 2 columns; v_1=1<<31, v_k = v_{k-1} ^ (v_{k-1}>>1)
    v=[1<<31]
    for k in range(1,32): v.append(v[-1]^(v[-1]>>1))
    for b in range(32):
        bit=(i>>np.uint64(b))&np.uint64(1)
        x0|=bit<<np.uint64(31-b)
        x1^=bit*np.uint64(v[b])
    return x0,x1
def mix(a):
    a=(a^(a>>np.uint64(33)))*np.uint64(0xff51afd7ed558ccd)&np.uint64(0xffffffffffffffff)
    a=(a^(a>>np.uint64(33)))*np.uint64(0xc4ceb9fe1a85ec53)&np.uint64(0xffffffffffffffff)
    return a^(a>>np.uint64(33))
def owen(x,seed):
    # nested uniform scramble of 32-bit values x (uint64 array), per seed (uint64 array broadcast)
    out=np.zeros_like(x)
    for l in range(32):
        prefix=x>>np.uint64(32-l) if l>0 else np.zeros_like(x)
        h=mix(prefix*np.uint64(0x9e3779b97f4a7c15)+seed*np.uint64(0x632be59bd9b4e019)+np.uint64(l*0x1234567))
        flip=(h>>np.uint64(17))&np.uint64(1)
        bit=((x>>np.uint64(31-l))&np.uint64(1))^flip
        out|=bit<<np.uint64(31-l)
    return out
def points(m,reps,rng):
    x0,x1=sobol2(m)
    seeds=rng.integers(0,2**62,size=(reps,1),dtype=np.uint64)
    X=owen(np.broadcast_to(x0,(reps,m)).copy(),seeds*np.uint64(2)+np.uint64(1))
    Y=owen(np.broadcast_to(x1,(reps,m)).copy(),seeds*np.uint64(2)+np.uint64(2))
    u=(X.astype(np.float64)+rng.random((reps,m)))/2**32
    v=(Y.astype(np.float64)+rng.random((reps,m)))/2**32
    return u,v

rng=np.random.default_rng(7)
R=4000
def halfplane_area(th,c):
    # area of {x in [0,1]^2 : cos th x + sin th y > c} by polygon clipping
    out=np.zeros(len(th))
    for i,(t,cc) in enumerate(zip(th,c)):
        nx,ny=np.cos(t),np.sin(t)
        poly=[(0,0),(1,0),(1,1),(0,1)]
        res=[]
        for k in range(4):
            p=poly[k]; q=poly[(k+1)%4]
            fp=nx*p[0]+ny*p[1]-cc; fq=nx*q[0]+ny*q[1]-cc
            if fp>0: res.append(p)
            if (fp>0)!=(fq>0):
                s=fp/(fp-fq); res.append((p[0]+s*(q[0]-p[0]),p[1]+s*(q[1]-p[1])))
        a=0
        for k in range(len(res)):
            x1,y1=res[k]; x2,y2=res[(k+1)%len(res)]; a+=x1*y2-x2*y1
        out[i]=abs(a)/2
    return out
G=np.linspace(0.5/512,1-0.5/512,512)
GX,GY=np.meshgrid(G,G)
def field(name,R):
    """returns f(u,v)->values (R,m) and integrals (R,)"""
    if name=='vedge':
        e=rng.random(R); return (lambda u,v:(u>e[:,None])*1.0), 1-e
    if name=='hedge':
        e=rng.random(R); return (lambda u,v:(v>e[:,None])*1.0), 1-e
    if name=='slant':
        th=rng.random(R)*np.pi*2; nx,ny=np.cos(th),np.sin(th)
        lo=np.minimum(0,nx)+np.minimum(0,ny); hi=np.maximum(0,nx)+np.maximum(0,ny)
        c=lo+(hi-lo)*(0.1+0.8*rng.random(R))
        return (lambda u,v:((nx[:,None]*u+ny[:,None]*v)>c[:,None])*1.0), halfplane_area(th,c)
    if name=='disc':
        cx=rng.random(R)*2-0.5; cy=rng.random(R)*2-0.5; r=0.3+rng.random(R)*1.2
        integ=np.array([(((GX-a)**2+(GY-b)**2)<rr*rr).mean() for a,b,rr in zip(cx,cy,r)])
        return (lambda u,v:(((u-cx[:,None])**2+(v-cy[:,None])**2)<(r*r)[:,None])*1.0), integ
    if name=='corner':
        e1=rng.random(R); e2=rng.random(R)
        return (lambda u,v:((u>e1[:,None])^(v>e2[:,None]))*1.0), (1-e1)*e2+e1*(1-e2)
    if name=='noise':
        return (lambda u,v:0.3*rng.standard_normal(u.shape)), np.zeros(R)
    if name=='vedge+noise':
        e=rng.random(R); return (lambda u,v:(u>e[:,None])*1.0+0.1*rng.standard_normal(u.shape)), 1-e
    if name=='ramp':
        return (lambda u,v:0.5*u+0.3*v+0.2*u*v), np.full(R,0.25+0.15+0.05)
    if name=='stripe':
        e=rng.random(R)*0.7; w=0.3
        return (lambda u,v:((u>e[:,None])&(u<e[:,None]+w))*1.0), np.full(R,w)
    if name=='line':
        e=rng.random(R); w=0.05
        integ=np.clip(e+w/2,0,1)-np.clip(e-w/2,0,1)
        return (lambda u,v:(np.abs(u-e[:,None])<w/2)*1.0), integ
    if name=='slantline':
        th=rng.random(R)*np.pi; nx,ny=np.cos(th),np.sin(th); w=0.05
        lo=np.minimum(0,nx)+np.minimum(0,ny); hi=np.maximum(0,nx)+np.maximum(0,ny)
        c=lo+(hi-lo)*(0.2+0.6*rng.random(R))
        integ=halfplane_area(th,c-w/2)-halfplane_area(th,c+w/2)
        return (lambda u,v:(np.abs(nx[:,None]*u+ny[:,None]*v-c[:,None])<w/2)*1.0), integ
    raise KeyError(name)
def plane_resid(u,v,f):
    m=u.shape[1]
    A=np.stack([np.ones_like(u),u,v],axis=2)  # R,m,3
    AtA=np.einsum('rmi,rmj->rij',A,A); Atf=np.einsum('rmi,rm->ri',A,f)
    coef=np.linalg.solve(AtA,Atf[...,None])[...,0]
    r=f-np.einsum('rmi,ri->rm',A,coef)
    b,c=coef[:,1],coef[:,2]
    sxx=((u-u.mean(1,keepdims=True))**2).sum(1); syy=((v-v.mean(1,keepdims=True))**2).sum(1)
    plane=(b*b*sxx+c*c*syy)/m**4
    return r,plane,b,c
def blocks(r,k):
    R,m=r.shape; B=r.reshape(R,k,m//k).mean(2)
    return ((B-B.mean(1,keepdims=True))**2).sum(1)/(k*(k-1))
def boxpairs(u,v,r,a):
    R,m=r.shape; n=int(np.log2(m)); b=n-1-a
    idx=(np.floor(u*2**a)*2**b+np.floor(v*2**b)).astype(np.int64)
    order=np.argsort(idx,axis=1,kind='stable')
    rs=np.take_along_axis(r,order,1); ids=np.take_along_axis(idx,order,1)
    ok=(ids[:,0::2]==ids[:,1::2]).all(1)
    d=rs[:,0::2]-rs[:,1::2]
    return (d*d).sum(1)/m**2, ok
def estimators(u,v,f):
    R,m=f.shape; n=int(np.log2(m))
    r,plane,b,c=plane_resid(u,v,f)
    k=4 if m<64 else 8
    vb=blocks(r,k)
    boxes=np.stack([boxpairs(u,v,r,a)[0] for a in range(n)],axis=1)  # R,n
    # gradient-chosen shape: minimise crossings 2^a |ny| + 2^b |nx| with normal ~ (b,c)
    g=np.stack([np.abs(b),np.abs(c)],1); g=g/np.maximum(np.linalg.norm(g,axis=1,keepdims=True),1e-300)
    cost=np.stack([2.0**a*g[:,1]+2.0**(n-1-a)*g[:,0] for a in range(n)],1)
    astar=np.argmin(cost,1)
    vstar=boxes[np.arange(R),astar]
    est={}
    est['old']=vb+plane
    mb=boxes.min(1)
    est['P:max(box*,blk/sqrtk)']=np.maximum(vstar,vb/np.sqrt(k))+plane
    est['S2:max(minbox,blk/sqrtk)']=np.maximum(mb,vb/np.sqrt(k))+plane
    sb=np.sort(boxes,axis=1)
    est['S4:mean2']=np.maximum(0.5*(sb[:,0]+sb[:,1]),vb/np.sqrt(k))+plane
    est['S5:second']=np.maximum(sb[:,1],vb/np.sqrt(k))+plane
    return est
def run(names,ms=(16,32,64,128)):
    for name in names:
        for m in ms:
            f,integ=field(name,R)
            u,v=points(m,R,rng)
            vals=f(u,v)
            err2=(vals.mean(1)-integ)**2
            est=estimators(u,v,vals)
            line=f"{name:12s} m={m:3d} mse={err2.mean():.2e} "
            for k,e in est.items():
                line+=f"| {k}: {e.mean()/err2.mean():5.2f} under={np.mean(e<err2/4):.2f} "
            print(line, flush=True)
if __name__=='__main__':
    run(sys.argv[1:] or ['vedge','hedge','slant','disc','corner','stripe','line','slantline','noise','vedge+noise','ramp'])
