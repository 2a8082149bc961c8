import sys; sys.path.insert(0,'/work/wt-feet/tests')
import numpy as np, ik_viewer as ik
from ik_viewer.edit import detect_contacts, clean_foot_skate
from skate_measures import *
clip=sys.argv[1]
if clip.endswith('.bvh'): s,mo=ik.load_bvh(clip); legs=MOTIONBUILDER_LEGS
else: s=ik.load_asf(clip); mo=ik.load_amc(sys.argv[2],s); legs=CMU_LEGS
c=detect_contacts(s,mo,[b for b in legs.bones if b[-4:] in ('foot','toes','Foot','Base')],fps=120.0)
out,rep=clean_foot_skate(s,mo,c)
M=0.0254/0.45
e0=end_points(s,mo); e1=end_points(s,out); masks=planted(e0,s,legs,M,120.)
pl=c.planted()
rows=[]
for b,m in masks.items():
    both=m[1:]&m[:-1]
    st=np.linalg.norm(np.diff(e1[:,s.index(b)][:,[0,2]],axis=0),axis=1)*M*1000
    st0=np.linalg.norm(np.diff(e0[:,s.index(b)][:,[0,2]],axis=0),axis=1)*M*1000
    for f in np.flatnonzero(both): rows.append((st[f],st0[f],b,f,''.join(str(int(x)) for x in pl[:,f])+'>'+''.join(str(int(x)) for x in pl[:,f+1])))
rows.sort(reverse=True)
tot=sum(r[0] for r in rows); print('total after',tot, 'top30 share', sum(r[0] for r in rows[:30])/tot)
for r in rows[:30]: print('%.1f (%.1f) %s f=%d %s'%r)
